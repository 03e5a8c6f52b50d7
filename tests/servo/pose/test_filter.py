"""12-state pose filter [004 eqs. 26–29]: exact constant-velocity prediction, angles, gating."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp, so3_log
from servo.pose.filter import PoseFilter, body_rates, rotation_from_rpy, rpy_from_rotation


def test_rpy_round_trip_and_body_rates(rng):
    for _ in range(20):
        rpy = rng.uniform([-3, -1.4, -3], [3, 1.4, 3])
        np.testing.assert_allclose(rpy_from_rotation(rotation_from_rpy(rpy)), rpy, atol=1e-12)
        rates = rng.normal(size=3)
        eps = 1e-7
        dR = rotation_from_rpy(rpy).T @ rotation_from_rpy(rpy + eps * rates)
        np.testing.assert_allclose(body_rates(rpy, rates), so3_log(dR) / eps, atol=1e-5)


def _pose(t: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.array([1.2, 0.3, -0.5])) @ so3_exp(np.array([0.0, 0.0, 0.5 * t]))
    T[:3, 3] = [0.1 + 0.2 * t, -0.05 * t, 0.5 - 0.1 * t]
    return T


def test_constant_velocity_pose_is_predicted_exactly():
    f = PoseFilter()
    f.reset(_pose(0.0))
    for k in range(1, 40):
        f.predict(0.04)
        f.update(_pose(0.04 * k))
    for k in range(40, 45):  # no more measurements: pure prediction
        P = f.predict(0.04)
        T = _pose(0.04 * k)
        assert np.linalg.norm(P[:3, 3] - T[:3, 3]) < 1e-6
        assert np.linalg.norm(so3_log(P[:3, :3].T @ T[:3, :3])) < 1e-6


def test_angles_stay_regular_through_pitch_90():
    f = PoseFilter()
    poses = [np.eye(4) for _ in range(60)]
    for k, T in enumerate(poses):  # pitch sweeps through +90 deg
        T[:3, :3] = rotation_from_rpy([0.0, math.radians(3 * k), 0.0])
    f.reset(poses[0])
    for T in poses[1:]:
        f.predict(0.04)
        est = f.update(T)
        assert np.linalg.norm(so3_log(est[:3, :3].T @ T[:3, :3])) < math.radians(0.5)


def test_gate_rejects_a_jump_and_keeps_the_prediction():
    f = PoseFilter()
    f.reset(_pose(0.0))
    f.predict(0.04)
    jump = _pose(0.0)
    jump[0, 3] += 0.2
    assert f.update(jump, gate=40.0) is None
    assert f.last_innovation_distance > 40.0
    assert abs(f.pose[0, 3] - _pose(0.0)[0, 3]) < 1e-3


def test_a_spin_free_model_is_not_gated_for_its_spin():
    # a measurement turned 40 deg about the object's own z axis (a can's unseen spin)
    spun = _pose(0.0)
    spun[:3, :3] = spun[:3, :3] @ so3_exp(np.array([0.0, 0.0, math.radians(40)]))
    for spin_free, accepted in ((False, False), (True, True)):
        f = PoseFilter()
        f.reset(_pose(0.0))
        f.predict(0.04)
        assert (f.update(spun, gate=40.0, spin_free=spin_free) is not None) == accepted
    tilted = _pose(0.0)  # a turn about another axis is still tested
    tilted[:3, :3] = tilted[:3, :3] @ so3_exp(np.array([math.radians(40), 0.0, 0.0]))
    f = PoseFilter()
    f.reset(_pose(0.0))
    f.predict(0.04)
    assert f.update(tilted, gate=40.0, spin_free=True) is None


def test_bad_input_is_named():
    f = PoseFilter()
    with pytest.raises(ConfigError, match="before reset"):
        f.predict(0.04)
    f.reset(np.eye(4))
    with pytest.raises(ConfigError, match="dt"):
        f.predict(0.0)
    with pytest.raises(ConfigError, match="finite"):
        f.update(np.full((4, 4), np.nan))


def test_a_decaying_velocity_brings_an_unmeasured_pose_to_rest():
    from servo.pose.filter import PoseFilterConfig

    f = PoseFilter(PoseFilterConfig(velocity_time_constant_s=0.25))
    f.reset(_pose(0.0))
    for k in range(1, 20):
        f.predict(0.04)
        f.update(_pose(0.04 * k))
    speed = np.linalg.norm(f.velocity[:3])
    assert speed > 0.1  # it learnt the motion (0.21 m/s)
    for _ in range(50):  # 2 s without measurements
        f.predict(0.04)
    assert np.linalg.norm(f.velocity[:3]) < 1e-3 * speed
    moved = f.pose[:3, 3] - _pose(0.04 * 19)[:3, 3]
    assert np.linalg.norm(moved) < 0.25 * speed * 1.01  # at most tau x speed, not 2 s x speed
