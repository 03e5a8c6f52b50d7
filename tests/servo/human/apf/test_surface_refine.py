"""Laplacian surface refinement to the silhouettes ([003 §V], [003 eq. 8])."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.apf.segmented_template import hull_mesh
from servo.human.apf.surface_refine import (
    RefineConfig,
    mesh_silhouette,
    refine_surface,
    uniform_laplacian,
    vertex_normals,
)
from servo.human.common.hull import VisualHull, VoxelGrid

CENTRE, RADIUS = np.array([0.0, 0.0, 1.0]), 0.3
CAM = CameraModel(np.array([[300.0, 0, 160], [0, 300.0, 120], [0, 0, 1]]), 320, 240)


@pytest.fixture(scope="module")
def sphere_mesh():
    grid = VoxelGrid.cube(CENTRE - 0.4, CENTRE + 0.4, 40)
    P = grid.centres()
    hull = VisualHull(grid, np.flatnonzero(np.linalg.norm(P - CENTRE, axis=1) <= RADIUS))
    return hull_mesh(hull)


def _silhouette(T):
    """The exact image of the sphere: pixels whose ray passes within RADIUS of the centre."""
    v, u = np.mgrid[0 : CAM.height, 0 : CAM.width]
    rays = (
        np.stack([(u - 160) / 300.0, (v - 120) / 300.0, np.ones_like(u, float)], -1) @ T[:3, :3].T
    )
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    c = CENTRE - T[:3, 3]
    along = rays @ c
    return (c @ c - along**2) <= RADIUS**2


def test_the_laplacian_annihilates_constants_and_normals_are_radial(sphere_mesh):
    vertices, faces = sphere_mesh
    L = uniform_laplacian(len(vertices), faces)
    assert np.allclose(L @ np.ones(len(vertices)), 0.0)
    n = vertex_normals(vertices, faces)
    radial = (vertices - CENTRE) / np.linalg.norm(vertices - CENTRE, axis=1, keepdims=True)
    cos = np.sum(n * radial, axis=1)
    assert np.median(np.abs(cos)) > 0.95  # up to the voxel staircase
    assert max(np.mean(cos > 0), np.mean(cos < 0)) > 0.99  # one orientation throughout


def test_refinement_pulls_a_shrunken_mesh_onto_the_silhouettes(sphere_mesh, camera_ring):
    vertices, faces = sphere_mesh
    poses = camera_ring(6, 2.5, 1.3, CENTRE)
    sils = [_silhouette(T) for T in poses]
    shrunk = CENTRE + 0.9 * (vertices - CENTRE)  # 3 cm inside everywhere
    refined, stats = refine_surface(shrunk, faces, sils, [CAM] * 6, poses)
    r0 = np.linalg.norm(shrunk - CENTRE, axis=1)
    r1 = np.linalg.norm(refined - CENTRE, axis=1)
    assert stats["rim_constraints"][0] > 100
    assert abs(np.median(r1) - RADIUS) < 0.4 * abs(np.median(r0) - RADIUS)

    def iou(v):
        m = [mesh_silhouette(v, faces, CAM, T) for T in poses]
        return np.mean([(a & s).sum() / (a | s).sum() for a, s in zip(m, sils, strict=True)])

    assert iou(refined) > iou(shrunk) + 0.05
    # with no silhouette weight the rigid prediction comes back unchanged
    same, _ = refine_surface(shrunk, faces, sils, [CAM] * 6, poses, RefineConfig(beta=0.0))
    assert np.allclose(same, shrunk, atol=1e-6)


def test_bad_refinement_input_is_refused(sphere_mesh):
    vertices, faces = sphere_mesh
    with pytest.raises(ConfigError, match="alpha"):
        RefineConfig(alpha=0.0)
    with pytest.raises(ConfigError, match="silhouette must be"):
        refine_surface(vertices, faces, [np.zeros((10, 10), bool)], [CAM], [np.eye(4)])
