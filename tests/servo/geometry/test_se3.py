import numpy as np
import pytest

from servo.geometry.se3 import (
    adjoint,
    hat,
    invert,
    se3_exp,
    se3_log,
    so3_exp,
    so3_log,
    transform_points,
    yaw_quaternion,
    yaw_rotation,
)


def random_twists(rng, n, max_angle=3.0):
    v = rng.normal(size=(n, 3)) * 0.5
    w = rng.normal(size=(n, 3))
    w *= (rng.uniform(0, max_angle, n) / np.linalg.norm(w, axis=1))[:, None]
    return np.hstack([v, w])


def test_exp_log_round_trip(rng):
    for xi in random_twists(rng, 200):
        T = se3_exp(xi)
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(se3_log(T), xi, atol=1e-8)


def test_so3_log_near_pi_and_identity(rng):
    for angle in (0.0, 1e-9, 1e-5, np.pi - 1e-6, np.pi - 1e-3):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        R = so3_exp(angle * u)
        np.testing.assert_allclose(so3_exp(so3_log(R)), R, atol=1e-7)


def test_exp_matches_numerical_matrix_exponential(rng):
    from scipy.linalg import expm

    for xi in random_twists(rng, 20):
        M = np.zeros((4, 4))
        M[:3, :3] = hat(xi[3:])
        M[:3, 3] = xi[:3]
        np.testing.assert_allclose(se3_exp(xi), expm(M), atol=1e-10)


def test_adjoint_maps_twists_between_frames(rng):
    # T exp(xi) T^-1 == exp(Ad_T xi)
    for xi, eta in zip(random_twists(rng, 20), random_twists(rng, 20), strict=True):
        T = se3_exp(eta)
        np.testing.assert_allclose(
            T @ se3_exp(0.3 * xi) @ invert(T), se3_exp(adjoint(T) @ (0.3 * xi)), atol=1e-10
        )


def test_invert_and_transform_points(rng):
    T = se3_exp(random_twists(rng, 1)[0])
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)
    p = rng.normal(size=(5, 3))
    np.testing.assert_allclose(transform_points(invert(T), transform_points(T, p)), p, atol=1e-12)


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError, match=r"\(6,\)"):
        se3_exp(np.zeros(5))
    with pytest.raises(ValueError, match=r"\(4, 4\)"):
        se3_log(np.eye(3))


def test_fit_rigid_recovers_a_motion_and_refuses_too_few_points():
    from servo.geometry.se3 import fit_rigid, so3_exp

    rng = np.random.default_rng(5)
    X = rng.normal(size=(6, 3))
    R = so3_exp(np.array([0.4, -1.1, 2.0]))  # a large turn, not near the identity
    t = np.array([0.3, -0.2, 1.5])
    R_fit, t_fit = fit_rigid(X, X @ R.T + t)
    assert np.allclose(R_fit, R, atol=1e-10) and np.allclose(t_fit, t, atol=1e-10)
    mirrored = X * [-1.0, 1.0, 1.0]  # a reflection is not a rotation: the fit stays proper
    assert np.isclose(np.linalg.det(fit_rigid(X, mirrored)[0]), 1.0)
    with pytest.raises(ValueError, match="fit_rigid"):
        fit_rigid(X[:2], X[:2])


def test_so3_log_many_matches_so3_log_near_zero_near_pi_and_in_between():
    from scipy.spatial.transform import Rotation

    from servo.geometry.se3 import so3_exp, so3_log_many

    rng = np.random.default_rng(11)
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.r_[0.0, 1e-9, 1e-5, rng.uniform(0, np.pi, 31), np.pi - 1e-3, np.pi - 1e-6,
                   np.pi - 1e-9, np.pi, np.pi, np.pi]  # fmt: skip
    w = axes * angles[:, None]
    R = np.array([so3_exp(v) for v in w])
    got = so3_log_many(R)
    assert got.shape == (40, 3)
    # the same rotation, the angle in [0, pi] (at exactly pi, u and -u are both right)
    assert np.allclose(np.array([so3_exp(v) for v in got]), R, atol=1e-9)
    assert np.allclose(np.linalg.norm(got, axis=1), angles, atol=1e-9)
    below_pi = angles < np.pi - 1e-7
    assert np.allclose(got[below_pi], w[below_pi], atol=1e-8)
    assert np.allclose(got[:34], Rotation.from_matrix(R[:34]).as_rotvec(), atol=1e-10)
    assert so3_log_many(R.reshape(4, 10, 3, 3)).shape == (4, 10, 3)


def test_yaw_rotation_and_quaternion_are_so3_exp_about_z(rng):
    from scipy.spatial.transform import Rotation

    for yaw in np.r_[0.0, np.pi, -np.pi / 2, rng.uniform(-4.0, 4.0, 20)]:
        R = yaw_rotation(yaw)
        np.testing.assert_allclose(R, so3_exp(np.array([0.0, 0.0, yaw])), atol=1e-12)
        q = yaw_quaternion(yaw)  # (w, x, y, z)
        np.testing.assert_allclose(Rotation.from_quat(q[[1, 2, 3, 0]]).as_matrix(), R, atol=1e-12)


def test_look_at_points_the_optical_axis_at_the_target_with_x_level(rng):
    from servo.geometry.se3 import look_at

    for _ in range(20):
        eye, target = rng.normal(size=3), rng.normal(size=3)
        T = look_at(eye, target)
        R = T[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(T[:3, 3], eye)
        # the target lies on the camera's +z axis, in front of it
        p_cam = R.T @ (target - eye)
        assert np.allclose(p_cam[:2], 0.0, atol=1e-12) and p_cam[2] > 0
        assert abs(R[2, 0]) < 1e-12  # x (image right) is level: no roll
        assert R[2, 1] < 0 or np.isclose(R[2, 1], 0.0)  # y (image down) points down
