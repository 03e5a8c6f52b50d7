"""Where an episode's wall time goes: the parts add up and land where they are spent."""

import time

import numpy as np
import pytest

from envs.timing import PARTS, Stopwatch, TimedModule
from servo.interfaces import Track2D, Tracker2D, TrackStatus


class SlowTracker:
    def start(self, frame, detection):
        time.sleep(0.02)
        return Track2D(np.zeros(2), np.zeros(2), (0, 0, 1, 1), TrackStatus.OK)

    def update(self, frame):
        time.sleep(0.01)
        return Track2D(np.zeros(2), np.zeros(2), (0, 0, 1, 1), TrackStatus.OK)

    colour = "red"  # not a Protocol method: passed through, not timed


def test_a_timed_module_keeps_its_protocol_and_books_its_calls():
    watch = Stopwatch()
    tracker = TimedModule(SlowTracker(), "tracker", watch)
    assert isinstance(tracker, Tracker2D) and tracker.colour == "red"
    t0 = time.perf_counter()
    tracker.start(None, None)
    for _ in range(3):
        assert tracker.update(None).status is TrackStatus.OK
    around = time.perf_counter() - t0
    # the calls' sleeps (0.05 s) are booked, and nothing beyond the time around the calls
    assert 0.05 <= watch.seconds["tracker"] <= around
    assert set(watch.seconds) == {"tracker"}
    record = watch.record(wall_s=1.0)
    assert set(record) == {*PARTS, "other"}
    assert record["other"] == pytest.approx(1.0 - watch.seconds["tracker"], abs=1e-3)


@pytest.mark.render
def test_an_episode_record_splits_its_wall_time_by_part():
    from envs.episode import run_episode
    from envs.tasks.fetch import FetchTaskConfig

    record = run_episode(FetchTaskConfig(time_limit=3.0), 0, "oracle")
    parts = record["wall_time_by_part_s"]
    assert set(parts) == {*PARTS, "other"} and all(v >= 0 for v in parts.values())
    assert sum(parts.values()) == pytest.approx(record["wall_time_s"], abs=0.01)
    # every control step renders the hand camera and steps the physics
    assert parts["render"] > 0 and parts["physics"] > 0 and parts["tracker"] > 0
