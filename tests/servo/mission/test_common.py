"""What the missions share: the phase clock and the settled-fingers test."""

import enum

from servo.mission.common import ModelMission, gripper_settled


class Ph(enum.Enum):
    A = "a"
    B = "b"


def test_phase_clock_sums_the_visits_of_a_phase():
    m = ModelMission("cup", "standalone", Ph.A, None, None, None)
    for t, phase in ((0.5, Ph.B), (0.75, Ph.A), (1.0, Ph.B)):
        m._t = t
        m._enter(phase)
    assert m.phase is Ph.B and m.durations == {"a": 0.75, "b": 0.25}


def test_gripper_settles_after_the_closing_time_on_a_steady_opening():
    steady = [0.04] * 6
    assert gripper_settled(1.0, 0.3, steady)
    assert not gripper_settled(0.8, 0.3, steady)  # closing for only 0.5 s
    assert not gripper_settled(1.0, 0.3, steady[:5])  # too few frames
    assert not gripper_settled(1.0, 0.3, [0.04] * 5 + [0.041])  # still moving
