"""Image-based visual servoing [004 eqs. 38–39]: the interaction matrix against
finite differences of the projection, and the closed loop on a kinematic camera."""

from __future__ import annotations

import numpy as np
import pytest

from servo.control.ibvs import IbvsGains, ibvs_twist, model_features, point_interaction_matrix
from servo.errors import ConfigError
from servo.geometry.se3 import invert, se3_exp, so3_exp, so3_log

BOX = np.array([[x, y, z] for x in (-0.06, 0.06) for y in (-0.03, 0.03) for z in (-0.09, 0.09)])


def test_interaction_matrix_matches_finite_differences(rng):
    P = rng.uniform([-0.3, -0.2, 0.4], [0.3, 0.2, 1.5], size=(6, 3))  # points, camera frame
    x, z = P[:, :2] / P[:, 2:], P[:, 2]
    J = point_interaction_matrix(x, z)
    for _ in range(5):
        twist = rng.normal(size=6) * [0.1, 0.1, 0.1, 0.3, 0.3, 0.3]
        dt = 1e-6
        # the camera moves by twist dt: scene points move the other way in its frame
        T_old_new = se3_exp(twist * dt)
        Pn = (P - T_old_new[:3, 3]) @ T_old_new[:3, :3]
        xdot = (Pn[:, :2] / Pn[:, 2:] - x).reshape(-1) / dt
        np.testing.assert_allclose(J @ twist, xdot, rtol=1e-4, atol=1e-6)


def _servo(T_cam_obj, T_cam_obj_star, gains, seconds=8.0, dt=0.01):
    """Move a kinematic camera with the law; return feature errors and camera positions."""
    f_star, z_star = model_features(T_cam_obj_star, BOX)
    T_world_cam, T_world_obj = np.eye(4), T_cam_obj.copy()
    errors, path = [], []
    for _ in range(int(seconds / dt)):
        T = invert(T_world_cam) @ T_world_obj
        f, z = model_features(T, BOX)
        twist, e = ibvs_twist(f, z, f_star, z_star, gains)
        errors.append(np.linalg.norm(e))
        path.append(T_world_cam[:3, 3].copy())
        T_world_cam = T_world_cam @ se3_exp(twist * dt)
    return np.array(errors), np.array(path), invert(T_world_cam) @ T_world_obj


def _pose(t, rotvec):
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.asarray(rotvec, float))
    T[:3, 3] = t
    return T


@pytest.mark.parametrize("depth", ["current", "desired", "mean"])
def test_error_decreases_exponentially_and_the_pose_converges(depth):
    gains = IbvsGains(gain=1.0, max_linear=10.0, max_angular=10.0, depth=depth)
    goal = _pose([0.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    start = _pose([0.03, -0.02, 0.55], [0.05, -0.08, 0.1])
    errors, _, final = _servo(start, goal, gains, seconds=6.0)
    assert np.all(np.diff(errors) <= 1e-12)  # monotone
    # ||e(t)|| ~ ||e0|| exp(-K t) for a small displacement: after 1 s within 20 % of e^-1
    ratio = errors[100] / errors[0]
    assert abs(ratio - np.exp(-1.0)) < 0.2 * np.exp(-1.0)
    assert np.linalg.norm(final[:3, 3] - goal[:3, 3]) < 1e-3
    assert np.linalg.norm(so3_log(final[:3, :3].T @ goal[:3, :3])) < np.radians(0.1)


@pytest.mark.parametrize("depth", ["current", "desired", "mean"])
def test_large_rotation_about_the_optical_axis_converges(depth):
    # [004 Fig. 15]-like: 90° about the optical axis plus an approach
    goal = _pose([0.0, 0.0, 0.45], [0.0, 0.0, 0.0])
    start = _pose([0.02, 0.01, 0.8], [0.0, 0.0, np.pi / 2])
    errors, path, final = _servo(start, goal, IbvsGains(gain=1.0, depth=depth), seconds=20.0)
    assert errors[-1] < 1e-3 * errors[0]
    assert np.linalg.norm(final[:3, 3] - goal[:3, 3]) < 2e-3
    assert np.linalg.norm(so3_log(final[:3, :3].T @ goal[:3, :3])) < np.radians(0.5)
    if depth == "current":
        # the classic camera retreat: the image-space straight lines of the
        # features first pull the camera back along its axis (away from the object)
        assert path[:, 2].min() < -0.02


def test_bad_inputs_are_named():
    with pytest.raises(ConfigError, match="depths must be finite"):
        point_interaction_matrix(np.zeros((2, 2)), [1.0, 0.0])
    with pytest.raises(ConfigError, match="depth 'median' unknown"):
        IbvsGains(depth="median")
    with pytest.raises(ConfigError, match=">= 3 current and desired"):
        ibvs_twist(np.zeros((2, 2)), np.ones(2), np.zeros((2, 2)), np.ones(2))
