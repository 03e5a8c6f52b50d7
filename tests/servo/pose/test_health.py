"""Track health: a run of drifting frames or of failed frames ends a track until reset."""

from __future__ import annotations

from servo.pose.health import TrackHealth
from servo.pose.tracker_config import EdgeTrackerConfig


def test_a_run_of_drifting_frames_gives_up_and_reset_starts_again():
    config = EdgeTrackerConfig(drift_projection_error_deg=10.0, drift_frames=3, max_coast_frames=5)
    health = TrackHealth(config)
    for _ in range(2):
        assert not health.drifted(True, 12.0)
        health.record(True)
    assert not health.drifted(True, 5.0)  # a good frame ends the run
    health.record(True)
    assert [health.drifted(True, 12.0) for _ in range(3)] == [False, False, True]
    health.record(False)  # the drifting frame is refused
    assert health.given_up
    health.reset()
    assert not health.given_up and health.drift_frames == 0


def test_more_failed_frames_than_max_coast_frames_give_up():
    health = TrackHealth(EdgeTrackerConfig(max_coast_frames=2))
    for _ in range(2):
        health.record(False)
        assert not health.given_up
    health.record(False)
    assert health.given_up
    health.record(True)
    assert not health.given_up
    assert not health.drifted(False, 90.0)  # a refused frame is no drifting frame
