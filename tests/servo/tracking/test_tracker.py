import cv2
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


def _lose(tracker, bg, p, c0):
    """Track the patch still at c0 for a few frames, then remove it until LOST."""
    for k in range(1, 10):
        tracker.update(frame(compose(bg, p, c0), 0.04 * k))
    statuses = [tracker.update(frame(bg, 1.0 + 0.04 * k)).status for k in range(8)]
    assert statuses[-1] is TrackStatus.LOST


def test_a_target_split_by_its_label_is_reacquired_when_it_comes_back_nearer(scene):
    """A label band of the background's colour across the target splits its colour
    into two blobs, neither centred on it; back 1.4 times larger, it is found again."""
    bg, p = scene
    p = p.copy()
    p[13:27] = (90, 90, 130)  # 14 px: wider than the selector's closing joins
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 41, 41), 2.0))
    _lose(tracker, bg, p, c0)
    near = cv2.resize(p, (58, 58), interpolation=cv2.INTER_LINEAR)
    c1 = np.array([220.0, 110.0])
    track = tracker.update(frame(compose(bg, near, c1), 2.0))
    assert track.status is TrackStatus.REACQUIRED
    assert np.linalg.norm(track.position - c1) < 4.0
    assert 1.2 < track.window[2] / 41 < 1.6  # the size it came back at, roughly


def test_a_same_coloured_distractor_is_not_taken_for_the_lost_target(scene):
    """Same print and red, but grey where the target is yellow: its pattern matches
    the first appearance, its colours do not; the target itself is reacquired."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 40, 40), 2.0))
    _lose(tracker, bg, p, c0)
    distractor = p.copy()
    distractor[(p[..., 0] > 200) & (p[..., 1] > 160) & (p[..., 2] < 100)] = (190, 190, 190)
    d1 = np.array([230.0, 90.0])
    for k in range(5):
        track = tracker.update(frame(compose(bg, distractor, d1), 2.0 + 0.04 * k))
        assert track.status is TrackStatus.LOST
    c1 = np.array([90.0, 150.0])
    track = tracker.update(frame(compose(compose(bg, distractor, d1), p, c1), 2.2))
    assert track.status is TrackStatus.REACQUIRED
    assert np.linalg.norm(track.position - c1) < 3.0


def test_bad_names_are_rejected():
    with pytest.raises(ConfigError, match="methods: RF, AF"):
        CueTracker("magic")
    with pytest.raises(ConfigError, match="weightings"):
        CueTracker("RF", "random")
