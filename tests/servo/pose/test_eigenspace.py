"""Eigenspace initial pose (paper 004 §5.2): exact recall, interpolation, offset compensation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, so3_log
from servo.interfaces import CameraFrame, Detection
from servo.pose.eigenspace import (
    EigenspaceConfig,
    EigenspaceInitializer,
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


@pytest.fixture(scope="module")
def trained():
    from envs.tasks.views import grid_views, render_views

    views = grid_views("rice_package", "baseline")
    model = EigenspacePoseModel().fit(views.images, views.T_cam_obj, views.windows, views.camera)
    # one view of the grid seen again, the camera aimed 6 cm beside the box
    az, el, d = 2 * math.pi * 3 / 8, math.radians(40.0), 0.6
    shifted = render_views(
        "rice_package",
        [(az, el, d, (0.06, -0.04)), (az, el, d, (0.0, 0.0)), (az, el, d, (0.03, 0.02), 0.6)],
    )
    return views, model, shifted


@pytest.mark.render
def test_a_training_view_maps_back_to_its_own_pose(trained):
    views, model, _ = trained
    for i in (0, 17, 50, 95):
        crop = crop_around(views.images[i], views.windows[i], model.config)
        T, d = model.query(crop, window_size(views.windows[i]))
        assert d[0] < 1e-6
        R = rotation_onto_ray(views.camera, views.windows[i, :2] + views.windows[i, 2:] / 2)
        T_back = np.eye(4)
        T_back[:3, :3], T_back[:3, 3] = R @ T[:3, :3], R @ T[:3, 3]
        np.testing.assert_allclose(T_back, views.T_cam_obj[i], atol=1e-4)


@pytest.mark.render
def test_offset_and_roll_compensation_follow_the_object(trained):
    """A training pose seen off-centre and rolled: placed as when centred. (Read with the
    nearest training poses: the manifold would read the resampled crop's small changes as
    a turn, up to a quarter of the paper's 45° grid step.)"""
    views, _, shifted = trained
    config = EigenspaceConfig(interpolation="inverse_distance")
    model = EigenspacePoseModel(config).fit(
        views.images, views.T_cam_obj, views.windows, views.camera
    )
    init = EigenspaceInitializer({"rice_package": model})
    errors = []
    for k in (0, 1, 2):  # off-centre, centred, off-centre with the camera rolled by 34°
        frame = CameraFrame("s", shifted.images[k], shifted.camera, shifted.T_world_cam[k], 0.0)
        T = init.initialize(frame, Detection("rice_package", tuple(shifted.windows[k]), 2.0))
        T_true = shifted.T_cam_obj[k]
        errors.append(np.linalg.norm(T[:3, 3] - T_true[:3, 3]))
        rot = np.degrees(np.linalg.norm(so3_log(T_true[:3, :3].T @ T[:3, :3])))
        assert rot < 6.0
    # the object 6-7 cm off the axis, or seen by a rolled camera, is placed as when centred
    assert max(errors) < 0.01
    # without compensation the same view would be off by the aim offset
    no_comp = np.linalg.norm(views.T_cam_obj[27][:3, 3] - shifted.T_cam_obj[0][:3, 3])
    assert no_comp > 0.05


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


@pytest.mark.render
def test_verified_hypotheses_refine_onto_the_edges(trained):
    from servo.pose.eigenspace import edge_verifier

    _, model, shifted = trained
    plain = EigenspaceInitializer({"rice_package": model})
    verified = EigenspaceInitializer({"rice_package": model}, verifier=edge_verifier())
    for k in range(3):
        frame = CameraFrame("s", shifted.images[k], shifted.camera, shifted.T_world_cam[k], 0.0)
        det = Detection("rice_package", tuple(shifted.windows[k]), 2.0)
        T_true = shifted.T_cam_obj[k]
        e_plain = np.linalg.norm(plain.initialize(frame, det)[:3, 3] - T_true[:3, 3])
        T = verified.initialize(frame, det)
        e_ver = np.linalg.norm(T[:3, 3] - T_true[:3, 3])
        rot = np.degrees(np.linalg.norm(so3_log(T_true[:3, :3].T @ T[:3, :3])))
        assert e_ver < 3e-3 and rot < 1.0
        assert e_ver <= max(e_plain, 1e-3)  # never worse than the unverified pose
