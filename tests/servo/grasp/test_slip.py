"""Slip monitor on estimated hand-object poses [004 §6.2]: noise and single-frame
outliers are no slip; a real slip is reported soon after it passes 1 cm."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.grasp.slip import SlipMonitorConfig, VisualSlipMonitor

DT = 0.04  # 25 Hz


def _pose(t, w=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.asarray(w, float))
    T[:3, 3] = t
    return T


NOISE_M, NOISE_RAD = 0.0015, np.radians(0.3)  # per axis: the model tracker's scatter


def _noisy(rng, T, sigma_m=NOISE_M, sigma_rad=NOISE_RAD) -> np.ndarray:
    N = _pose(rng.normal(0, sigma_m, 3), rng.normal(0, sigma_rad, 3))
    return T @ N


GRASP = _pose([0.0, 0.0, 0.03], [0.0, 0.0, 0.4])


def test_noise_and_a_single_outlier_are_no_slip(rng):
    monitor = VisualSlipMonitor()
    monitor.start(_noisy(rng, GRASP))
    for k in range(400):
        T = _noisy(rng, GRASP)
        if k == 150:  # the tracker jumps 3 cm for one frame
            T = GRASP @ _pose([0.03, 0.0, 0.0])
        assert not monitor.update(T).slipping, k


@pytest.mark.parametrize("direction", [(0, 0, 1.0), (1.0, 0, 0), (0, -0.6, 0.8)])
def test_a_slip_is_reported_within_0_2_s_of_passing_1_cm(rng, direction):
    monitor = VisualSlipMonitor()
    monitor.start(_noisy(rng, GRASP))
    u = np.asarray(direction) / np.linalg.norm(direction)
    t_start, speed = 2.0, 0.05  # pulled out at 5 cm/s after 2 s
    detected = None
    for k in range(1, 200):
        t = k * DT
        shift = max(0.0, t - t_start) * speed
        state = monitor.update(_noisy(rng, GRASP @ _pose(u * shift)))
        if state.slipping:
            detected = t
            break
    assert detected is not None and detected > t_start
    t_1cm = t_start + 0.01 / speed
    assert detected - t_1cm <= 0.2
    # the reported change points along the slip
    assert state.dT_hand_obj[:3, 3] @ u > 0.8 * np.linalg.norm(state.dT_hand_obj[:3, 3])


def test_a_turn_in_the_hand_is_a_slip(rng):
    monitor = VisualSlipMonitor()
    monitor.start(GRASP)
    states = [monitor.update(_noisy(rng, GRASP @ _pose([0, 0, 0], [0, np.radians(2) * k, 0])))
              for k in range(10)]  # fmt: skip
    assert states[-1].slipping and not states[4].slipping


def test_bad_input_is_named():
    monitor = VisualSlipMonitor()
    with pytest.raises(ConfigError, match="before start"):
        monitor.update(np.eye(4))
    with pytest.raises(ConfigError, match="finite"):
        monitor.start(np.full((4, 4), np.nan))
    with pytest.raises(ConfigError, match="thresholds"):
        SlipMonitorConfig(translation_m=0.0)
