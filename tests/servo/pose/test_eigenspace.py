"""Eigenspace pose model [004 §5.2]: exact recall, interpolation on the pose manifold."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, so3_log
from servo.pose.eigenspace import (
    EigenspaceConfig,
    EigenspacePoseModel,
    ManifoldPatch,
    crop_around,
    interpolate_poses,
    rotation_onto_ray,
    window_size,
)

CAMERA = CameraModel.from_fovy(math.radians(60), 320, 240)


def _pose(w, t):
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.asarray(w, float))
    T[:3, 3] = t
    return T


def test_interpolation_lands_between_the_neighbours():
    A = _pose([0.1, 0.2, 0.0], [0.0, 0.0, 0.5])
    B = _pose([0.1, 0.2, 0.4], [0.1, 0.0, 0.7])
    M = interpolate_poses(np.stack([A, B]), np.array([1.0, 1.0]))
    angle = lambda X, Y: np.linalg.norm(so3_log(X[:3, :3].T @ Y[:3, :3]))  # noqa: E731
    np.testing.assert_allclose(angle(A, M), angle(A, B) / 2, atol=1e-3)
    np.testing.assert_allclose(angle(M, B), angle(A, B) / 2, atol=1e-3)
    np.testing.assert_allclose(M[:3, 3], (A[:3, 3] + B[:3, 3]) / 2)
    near_A = interpolate_poses(np.stack([A, B]), np.array([0.1, 1.0]))
    assert angle(A, near_A) < angle(B, near_A)
    assert interpolate_poses(np.stack([A, B]), np.array([0.0, 1.0])) is not A  # a copy
    np.testing.assert_array_equal(interpolate_poses(np.stack([A, B]), np.array([0.0, 1.0])), A)


def test_the_closest_manifold_point_interpolates_inside_its_triangles():
    """Two neighbours at eigenspace offsets e1, e2 and rotation vectors w1, w2: a point
    inside their triangle reads a d1 + b d2 -> a w1 + b w2 exactly; beyond a neighbour
    it stops there; behind p0 it stays at p0 (no extrapolation)."""
    w = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.0]])
    patch = ManifoldPatch(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), w)
    delta, dist = patch.closest(np.array([0.5, 0.25, 0.0]))
    np.testing.assert_allclose(delta, 0.5 * w[0] + 0.25 * w[1], atol=1e-12)
    assert dist == pytest.approx(0.0, abs=1e-9)
    delta, dist = patch.closest(np.array([0.5, 0.25, 0.3]))  # off the manifold
    np.testing.assert_allclose(delta, 0.5 * w[0] + 0.25 * w[1], atol=1e-12)
    assert dist == pytest.approx(0.3)
    delta, dist = patch.closest(np.array([2.0, 0.0, 0.0]))
    np.testing.assert_allclose(delta, w[0], atol=1e-12)
    assert dist == pytest.approx(1.0)
    delta, dist = patch.closest(np.array([-1.0, -0.5, 0.0]))
    np.testing.assert_allclose(delta, 0.0, atol=1e-12)
    assert dist == pytest.approx(math.hypot(1.0, 0.5))


def test_rotation_onto_ray_turns_the_axis_onto_the_pixel_ray(rng):
    for uv in rng.uniform([0, 0], [320, 240], (10, 2)):
        R = rotation_onto_ray(CAMERA, uv)
        p = R @ np.array([0.0, 0.0, 0.8])
        np.testing.assert_allclose(CAMERA.project(p[None])[0], uv, atol=1e-9)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_crop_is_scale_normalised_and_unit_norm(rng):
    img = rng.integers(0, 255, (240, 320, 3), dtype=np.uint8)
    c = crop_around(img, (100, 80, 40, 30), EigenspaceConfig())
    assert c.shape == (100, 100, 3)
    assert abs(np.linalg.norm(c) - 1.0) < 1e-5
    assert window_size((0, 0, 40, 10)) == 20.0


@pytest.mark.render
def test_a_training_view_maps_back_to_its_own_pose(trained):
    views, model, _ = trained
    for i in (0, 17, 50, 95):
        crop = crop_around(views.images[i], views.windows[i], model.config)
        T, d = model.query(crop, window_size(views.windows[i]))
        assert d[0] < 1e-5  # float32 rounding; the next nearest view lies beyond 1e-2
        R = rotation_onto_ray(views.camera, views.windows[i, :2] + views.windows[i, 2:] / 2)
        T_back = np.eye(4)
        T_back[:3, :3], T_back[:3, 3] = R @ T[:3, :3], R @ T[:3, 3]
        np.testing.assert_allclose(T_back, views.T_cam_obj[i], atol=1e-4)


@pytest.mark.render
def test_a_view_between_grid_poses_is_read_between_them(trained):
    """Views between the paper's grid poses (22.5° from the nearest azimuths): the
    closest point on the manifold is within 5° of the truth and less than half as far
    off as the inverse-distance mean of the nearest training poses."""
    from envs.tasks.views import render_views

    views, model, _ = trained
    nearest = EigenspacePoseModel(EigenspaceConfig(interpolation="inverse_distance")).fit(
        views.images, views.T_cam_obj, views.windows, views.camera
    )
    spec = [
        (2 * math.pi * a / 8, math.radians(e), 0.6, (0.0, 0.0))
        for a, e in ((3.5, 40.0), (6.5, 47.5), (4.25, 40.0))
    ]
    between = render_views("rice_package", spec)
    for k in range(len(spec)):
        window = between.windows[k]
        R = rotation_onto_ray(between.camera, window[:2] + window[2:] / 2)
        errors = []
        for m in (model, nearest):
            T, _ = m.query(crop_around(between.images[k], window, m.config), window_size(window))
            R_true = between.T_cam_obj[k][:3, :3]
            errors.append(np.degrees(np.linalg.norm(so3_log(R_true.T @ R @ T[:3, :3]))))
        assert errors[0] < 5.0
        assert errors[0] < 0.5 * errors[1]
