"""A slow human tracker's estimates arrive late, in simulated time, by its own time."""

from __future__ import annotations

import numpy as np
import pytest

from envs.latency import DeliveredLate
from servo.errors import ConfigError
from servo.interfaces import HumanPose, TrackStatus

PERIOD = 0.04


class Clocked:
    """A tracker that takes ``cost_s`` of the test's clock per update and reports the
    simulated time it was called at as its one joint's x."""

    def __init__(self, sim_time, clock, cost_s):
        self.sim_time, self.clock, self.cost_s = sim_time, clock, cost_s

    def update(self, frames):
        self.clock[0] += self.cost_s
        P = np.array([[self.sim_time[0], 0.0, 0.0]])
        return HumanPose(np.zeros(1), P, TrackStatus.OK, ("root",))


def run(cost_s, steps=20):
    sim_time, clock = [0.0], [0.0]
    late = DeliveredLate(
        Clocked(sim_time, clock, cost_s), lambda: sim_time[0], PERIOD, lambda: clock[0]
    )
    seen = []
    for k in range(steps):
        sim_time[0] = k * PERIOD
        pose = late.update({})
        seen.append(None if pose.status is TrackStatus.LOST else pose.joint_positions[0, 0])
    return late, seen


def test_a_tracker_within_the_control_period_delivers_at_once():
    late, seen = run(0.03)
    assert seen == pytest.approx([k * PERIOD for k in range(20)])
    assert late.updates == late.delivered == 20


def test_a_slow_tracker_delivers_late_by_its_own_time_and_skips_frames_meanwhile():
    late, seen = run(0.1)  # 2.5 periods: each estimate 3 periods late
    assert seen[:3] == [None, None, None]  # LOST until the first arrives
    assert seen[3] == pytest.approx(0.0)  # the estimate of t = 0, at t = 3 periods
    assert seen[6] == pytest.approx(3 * PERIOD)  # the next ran on the frames of t = 3 periods
    assert late.updates == 7 and late.delivered == 6  # one every 3 periods: 8.3 Hz
    with pytest.raises(ConfigError, match="period_s"):
        DeliveredLate(None, lambda: 0.0, 0.0)
