import numpy as np
import pytest

from servo.errors import ConfigError
from servo.interfaces import Detection, TrackStatus
from servo.tracking import CueTracker

from .conftest import compose, frame


@pytest.mark.parametrize("method", ["RF", "AF", "colour", "ssd"])
def test_a_moving_patch_is_tracked(scene, method):
    bg, p = scene
    c0 = np.array([100.0, 120.0])
    tracker = CueTracker(method)
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (c0[0] - 20, c0[1] - 20, 40, 40), 2.0))
    v = np.array([2.0, 0.5])
    errors = []
    for k in range(1, 60):
        track = tracker.update(frame(compose(bg, p, c0 + k * v), 0.04 * k))
        assert track.status is not TrackStatus.LOST
        errors.append(np.linalg.norm(track.position - (c0 + k * v)))
    assert np.median(errors) < 3.0 and max(errors) < 8.0


def test_target_removed_then_shown_again_is_reacquired_where_it_is(scene):
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 40, 40), 2.0))
    for k in range(1, 10):
        tracker.update(frame(compose(bg, p, c0), 0.04 * k))
    statuses = [tracker.update(frame(bg, 1.0 + 0.04 * k)).status for k in range(8)]
    assert statuses[-1] is TrackStatus.LOST
    c1 = np.array([230.0, 90.0])  # it comes back elsewhere
    track = tracker.update(frame(compose(bg, p, c1), 2.0))
    assert track.status is TrackStatus.REACQUIRED
    assert np.linalg.norm(track.position - c1) < 3.0
    track = tracker.update(frame(compose(bg, p, c1), 2.04))
    assert track.status is TrackStatus.OK


def test_bad_names_are_rejected():
    with pytest.raises(ConfigError, match="methods: RF, AF"):
        CueTracker("magic")
    with pytest.raises(ConfigError, match="weightings"):
        CueTracker("RF", "random")
