"""Temporal SFS [000 §2.3]: a textured sphere's rigid motion from its CSPs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, so3_log, transform
from servo.human.common import VoxelGrid, carve
from servo.human.sfs.csp import CspConfig, colored_surface_points
from servo.human.sfs.temporal_sfs import FrameViews, _bilinear, align_rigid, refined_hull

CAM = CameraModel.from_fovy(math.radians(40), 240, 180)
CENTRE, RADIUS = np.array([0.05, -0.04, 1.0]), 0.3
CONFIG = CspConfig(boundary_step_px=4, near_m=1.2, far_m=2.8, step_m=0.004)


def _frame(render, poses, T_obj):
    views = [render(CAM, T, T_obj, RADIUS) for T in poses]
    images, sils = [v[0] for v in views], [v[1] for v in views]
    grid = VoxelGrid.cube(T_obj[:3, 3] - 0.45, T_obj[:3, 3] + 0.45, 64)
    hull = carve(grid, sils, [CAM] * len(poses), poses).points()
    return images, sils, colored_surface_points(images, sils, [CAM] * len(poses), poses, hull,
                                                CONFIG)  # fmt: skip


def test_the_rigid_motion_is_recovered_from_csps_and_images(camera_ring, textured_sphere):
    render, _ = textured_sphere
    poses = camera_ring(8, 2.0, 1.6, CENTRE, 0.1)
    T0 = transform(np.eye(3), CENTRE)
    turn = so3_exp(np.array([0.02, -0.03, math.radians(8)]))  # mostly about the vertical
    T1 = transform(turn, CENTRE + [0.02, -0.01, 0.005])
    im0, s0, c0 = _frame(render, poses, T0)
    im1, s1, c1 = _frame(render, poses, T1)
    T_true = T1 @ np.linalg.inv(T0)
    T_est, info = align_rigid(c0, (im0, s0), c1, (im1, s1), [CAM] * 8, poses)
    assert info["cost"] < 0.5 * info["cost_start"]
    rot_err = np.degrees(np.linalg.norm(so3_log(T_est[:3, :3].T @ T_true[:3, :3])))
    # the sphere's centre moves as the motion says
    centre_err = np.linalg.norm(T_est[:3, :3] @ CENTRE + T_est[:3, 3] - T1[:3, 3])
    assert rot_err < 1.0 and centre_err < 0.003, (rot_err, centre_err)
    # a hull from both frames (16 views of the body) is tighter than either frame's
    grid = VoxelGrid.cube(CENTRE - 0.45, CENTRE + 0.45, 64)
    one = carve(grid, s0, [CAM] * 8, poses)
    both = refined_hull(grid, [s0, s1], [CAM] * 8, poses, [np.eye(4), T_est])
    sphere = 4 / 3 * math.pi * RADIUS**3
    assert sphere * 0.97 < both.volume_m3 < one.volume_m3
    inside = np.linalg.norm(grid.centres() - CENTRE, axis=1) < RADIUS - 0.01
    assert both.mask().ravel()[inside].mean() > 0.99


def test_bad_input_is_named(camera_ring):
    poses = camera_ring(2, 2.0, 1.6, CENTRE, 0.1)
    with pytest.raises(ConfigError, match="one motion per frame"):
        refined_hull(VoxelGrid.cube((0, 0, 0), (1, 1, 1), 8), [[], []], [CAM] * 2, poses, [])


def test_the_stacked_views_sample_as_each_view_does(camera_ring, rng):
    """All (point, view) pairs sampled at once give each view's own bilinear samples:
    [000 eqs. 1–2]'s residuals in the per-view order, colour inside and distance outside."""
    cam = CameraModel.from_fovy(math.radians(45), 320, 240)
    poses = camera_ring(3, 3.0, 1.0, (0.0, 0.0, 0.0))
    images = [rng.integers(0, 256, (240, 320, 3)).astype(np.uint8) for _ in poses]
    sils = [np.zeros((240, 320), bool) for _ in poses]
    for s in sils:
        s[70:170, 110:210] = True
    views = FrameViews(images, sils, [cam] * 3, poses)
    P = rng.normal(0.0, 0.3, (300, 3))
    colours = rng.uniform(0, 255, (300, 3))
    seen = rng.random((300, 3)) < 0.7
    expected_colour, expected_dist = [], []
    for j in range(3):
        idx = np.flatnonzero(seen[:, j])
        d, colour = views.sample(j, P[idx])
        inside = d <= 0.5
        expected_colour.append(((colour - colours[idx]) * inside[:, None]).ravel())
        expected_dist.append(10.0 * d * ~inside)
        # the per-view sample is the bilinear interpolation of the image itself
        Pc = P[idx] @ views.T_cam_world[j][:3, :3].T + views.T_cam_world[j][:3, 3]
        u, v = cam.fx * Pc[:, 0] / Pc[:, 2] + cam.cx, cam.fy * Pc[:, 1] / Pc[:, 2] + cam.cy
        np.testing.assert_allclose(colour, _bilinear(images[j].astype(np.float32), u, v),
                                   atol=1e-3)  # fmt: skip
    r = views.residuals(P, colours, seen, 10.0)
    np.testing.assert_allclose(r, np.concatenate(expected_colour + expected_dist), atol=1e-3)
    assert np.sum(r != 0) > 100  # both terms present
