"""Visual hull by voxel carving against shapes whose silhouette cones are known exactly."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common import VoxelGrid, carve

W, H = 400, 300
CAM = CameraModel.from_fovy(math.radians(40), W, H)
CENTRE = np.array([0.0, 0.0, 0.5])


def _rays(T: np.ndarray) -> np.ndarray:
    """(H, W, 3) unit ray directions of every pixel centre, world frame."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    d = np.stack([(u - CAM.cx) / CAM.fx, (v - CAM.cy) / CAM.fy, np.ones_like(u, float)], -1)
    d = d @ T[:3, :3].T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _sphere_silhouette(T, centre, r):
    d = _rays(T)
    c = centre - T[:3, 3]
    along = d @ c
    return np.linalg.norm(c - along[..., None] * d, axis=-1) <= r


def _box_corners(lower, upper):
    return np.array(np.meshgrid(*zip(lower, upper, strict=True))).reshape(3, -1).T


def _project(T, P):
    Pc = (P - T[:3, 3]) @ T[:3, :3]
    return np.column_stack([CAM.fx * Pc[:, 0] / Pc[:, 2] + CAM.cx,
                            CAM.fy * Pc[:, 1] / Pc[:, 2] + CAM.cy])  # fmt: skip


def _box_silhouette(T, lower, upper):
    uv = _project(T, _box_corners(lower, upper))
    poly = cv2.convexHull(uv.astype(np.float32))[:, 0, :].astype(np.float64)
    # the pixels whose centres lie in the projected (convex) polygon
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    pts = np.column_stack([u.ravel(), v.ravel()]).astype(np.float64)
    edges = np.roll(poly, -1, axis=0) - poly
    cross = edges[:, 0][:, None] * (pts[:, 1][None] - poly[:, 1][:, None]) - edges[:, 1][
        :, None
    ] * (pts[:, 0][None] - poly[:, 0][:, None])
    return (np.all(cross >= 0, axis=0) | np.all(cross <= 0, axis=0)).reshape(H, W)


def _cone_volume(inside_all_cones, lower, upper, rng, n=400_000):
    """Monte Carlo volume of the cones' intersection inside the box [lower, upper]."""
    P = rng.uniform(lower, upper, (n, 3))
    share = inside_all_cones(P).mean()
    return share * np.prod(np.subtract(upper, lower)), np.sqrt(share * (1 - share) / n)


def test_sphere_hull_matches_the_cone_intersection_within_the_resolution(rng, camera_ring):
    r = 0.25
    poses = camera_ring(8, 2.0, 1.1, CENTRE, 0.3)
    sils = [_sphere_silhouette(T, CENTRE, r) for T in poses]
    lower, upper = CENTRE - 0.4, CENTRE + 0.4

    def in_cones(P):
        ok = np.ones(len(P), dtype=bool)
        for T in poses:
            c, d = CENTRE - T[:3, 3], P - T[:3, 3]
            # the ray towards P passes within r of the centre
            along = np.sum(d * c, axis=1) / np.linalg.norm(d, axis=1)
            ok &= np.sum(c * c) - along**2 <= r * r
        return ok

    exact, se = _cone_volume(in_cones, lower, upper, rng)
    sphere = 4 / 3 * math.pi * r**3
    assert exact > sphere  # finite views: a hull always holds its object
    for n in (48, 96):
        grid = VoxelGrid.cube(lower, upper, n)
        hull = carve(grid, sils, [CAM] * 8, poses)
        h = float(grid.voxel_size_m[0])
        # surface area of the hull (~ the sphere's, a little more) x one voxel
        bound = 1.2 * 4 * math.pi * r**2 * h + 4 * se * 0.8**3
        assert abs(hull.volume_m3 - exact) < bound, (n, hull.volume_m3, exact, bound)
        # every voxel centre inside the sphere survives
        centres = grid.centres()
        inside = np.linalg.norm(centres - CENTRE, axis=1) <= r
        assert np.all(hull.mask().ravel()[inside])


def test_box_hull_matches_the_cone_intersection_within_the_resolution(rng, camera_ring):
    lower_b, upper_b = CENTRE + [-0.2, -0.1, -0.15], CENTRE + [0.15, 0.2, 0.25]
    poses = camera_ring(6, 2.0, 1.1, CENTRE, 0.3)
    sils = [_box_silhouette(T, lower_b, upper_b) for T in poses]

    def in_cones(P):
        ok = np.ones(len(P), dtype=bool)
        for T, s in zip(poses, sils, strict=True):
            uv = np.rint(_project(T, P)).astype(int)
            good = (uv[:, 0] >= 0) & (uv[:, 0] < W) & (uv[:, 1] >= 0) & (uv[:, 1] < H)
            hit = np.zeros(len(P), dtype=bool)
            hit[good] = s[uv[good, 1], uv[good, 0]]
            ok &= hit
        return ok

    lower, upper = CENTRE - 0.4, CENTRE + 0.4
    exact, se = _cone_volume(in_cones, lower, upper, rng)
    box = float(np.prod(upper_b - lower_b))
    assert exact >= box * 0.99
    grid = VoxelGrid.cube(lower, upper, 96)
    hull = carve(grid, sils, [CAM] * 6, poses)
    area = 2 * (0.35 * 0.3 + 0.35 * 0.4 + 0.3 * 0.4)
    bound = 1.2 * area * float(grid.voxel_size_m[0]) + 4 * se * 0.8**3
    assert abs(hull.volume_m3 - exact) < bound


def test_coarse_to_fine_carves_exactly_the_same_voxels(camera_ring):
    poses = camera_ring(8, 2.0, 1.1, CENTRE, 0.3)
    sils = [_sphere_silhouette(T, CENTRE + [0.05, -0.03, 0.0], 0.2) for T in poses]
    grid = VoxelGrid.cube(CENTRE - 0.4, CENTRE + 0.4, 64)
    for test in ("centre", "dilate", "corners"):
        flat = carve(grid, sils, [CAM] * 8, poses, test=test, coarse_factor=1)
        fine = carve(grid, sils, [CAM] * 8, poses, test=test, coarse_factor=4)
        assert np.array_equal(flat.occupied, fine.occupied), test
    centre = set(carve(grid, sils, [CAM] * 8, poses, test="centre").occupied)
    dilate = set(carve(grid, sils, [CAM] * 8, poses, test="dilate").occupied)
    assert centre < dilate  # conservative: more, never fewer


def test_a_view_that_does_not_see_a_voxel_carves_it_unless_told_otherwise(camera_ring):
    poses = camera_ring(4, 2.0, 1.1, CENTRE, 0.3)
    sils = [np.ones((H, W), dtype=bool) for _ in poses]  # everything is foreground
    grid = VoxelGrid.cube(CENTRE - 3.0, CENTRE + 3.0, 32)
    seen_by_all = carve(grid, sils, [CAM] * 4, poses)
    everything = carve(grid, sils, [CAM] * 4, poses, unseen="keep")
    assert len(everything.occupied) == 32**3
    assert 0 < len(seen_by_all.occupied) < 32**3


def test_bad_input_is_named():
    grid = VoxelGrid.cube((0, 0, 0), (1, 1, 1), 8)
    sil = np.zeros((H, W), dtype=bool)
    with pytest.raises(ConfigError, match="equally many"):
        carve(grid, [sil, sil], [CAM], [np.eye(4)])
    with pytest.raises(ConfigError, match="silhouette 0 has shape"):
        carve(grid, [np.zeros((10, 10), bool)], [CAM], [np.eye(4)])
    with pytest.raises(ConfigError, match="unknown pixel test 'edges'"):
        carve(grid, [sil], [CAM], [np.eye(4)], test="edges")
    with pytest.raises(ConfigError, match="lower < upper"):
        VoxelGrid((0, 0, 0), (1, 0, 1), (4, 4, 4))
