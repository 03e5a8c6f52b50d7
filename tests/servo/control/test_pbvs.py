"""PBVS [004 eqs. 30–37] on a kinematic eye-in-hand camera, no simulator."""

import numpy as np
import pytest

from servo.control.law import Convergence, saturate_twist
from servo.control.pbvs import PbvsGains, desired_ee_pose, pbvs_error, pbvs_twist
from servo.geometry.se3 import invert, so3_exp, transform

T_EE_CAM = transform(so3_exp([0.17, 0.0, 0.0]), [0.0, -0.07, -0.08])  # hand-eye
T_BASE_OBJ = transform(so3_exp([0.0, 0.0, 0.7]), [0.7, 0.1, 0.83])
T_OBJ_EE_DESIRED = transform(
    np.column_stack([[0, 1, 0], [1, 0, 0], [0, 0, -1]]).astype(float), [0.0, 0.0, 0.155]
)


MAX_ROTATION = np.deg2rad(45)


def random_start(rng, max_t=0.30, max_r=MAX_ROTATION):
    T_goal = T_BASE_OBJ @ T_OBJ_EE_DESIRED
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    d = rng.normal(size=3)
    d *= rng.uniform(0.05, max_t) / np.linalg.norm(d)
    offset = transform(so3_exp(axis * rng.uniform(0.1, max_r)), d)
    return offset @ T_goal


def servo_kinematic(T_base_ee, gains, dt=0.04, steps=600):
    """The camera sees the object's true pose; the arm realises the twist exactly."""
    errors, positions = [], []
    for _ in range(steps):
        T_base_cam = T_base_ee @ T_EE_CAM
        T_cam_obj = invert(T_base_cam) @ T_BASE_OBJ
        target = desired_ee_pose(T_base_cam, T_cam_obj, T_OBJ_EE_DESIRED)
        twist, e = pbvs_twist(T_base_ee, target, gains)
        errors.append(e)
        positions.append(T_base_ee[:3, 3].copy())
        if Convergence().reached(e):
            break
        # The origin moves with R v, the frame turns with w (the Cartesian
        # velocity interface's meaning of a twist).
        R = T_base_ee[:3, :3]
        T_base_ee = transform(R @ so3_exp(twist[3:] * dt), T_base_ee[:3, 3] + R @ twist[:3] * dt)
    return np.array(errors), np.array(positions)


def test_converges_from_random_offsets_with_monotone_error(rng):
    for _ in range(30):
        errors, _ = servo_kinematic(random_start(rng), PbvsGains())
        assert Convergence().reached(errors[-1])
        norms = np.linalg.norm(errors, axis=1)
        assert np.all(np.diff(norms) < 1e-12)
        # Translation and rotation errors each decrease too (decoupled law).
        assert np.all(np.diff(np.linalg.norm(errors[:, :3], axis=1)) < 1e-12)
        assert np.all(np.diff(np.linalg.norm(errors[:, 3:], axis=1)) < 1e-12)


def test_end_effector_moves_on_a_straight_line(rng):
    _, positions = servo_kinematic(random_start(rng), PbvsGains(max_linear=10, max_angular=10))
    start, end = positions[0], positions[-1]
    direction = (end - start) / np.linalg.norm(end - start)
    rel = positions - start
    off_line = np.linalg.norm(rel - np.outer(rel @ direction, direction), axis=1)
    assert off_line.max() < 1e-6


def test_error_is_zero_at_the_desired_pose_and_signs_are_right():
    T = T_BASE_OBJ @ T_OBJ_EE_DESIRED
    np.testing.assert_allclose(pbvs_error(T, T), 0.0, atol=1e-12)
    T_off = T.copy()
    T_off[0, 3] += 0.05  # 5 cm too far along base x
    twist, e = pbvs_twist(T_off, T, PbvsGains(gain=1.0))
    assert e[0] == pytest.approx(0.05)
    v_base = T_off[:3, :3] @ twist[:3]
    np.testing.assert_allclose(v_base, [-0.05, 0, 0], atol=1e-12)


def test_saturation_keeps_direction():
    tw = np.array([0.3, 0.4, 0.0, 0.0, 0.0, 2.0])
    s = saturate_twist(tw, 0.1, 0.5)
    assert np.linalg.norm(s[:3]) <= 0.1 + 1e-12 and np.linalg.norm(s[3:]) <= 0.5 + 1e-12
    np.testing.assert_allclose(s / np.linalg.norm(s), tw / np.linalg.norm(tw))
