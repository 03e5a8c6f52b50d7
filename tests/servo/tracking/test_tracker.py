import cv2
import numpy as np
import pytest

from servo.errors import ConfigError
from servo.interfaces import Detection, TrackStatus
from servo.tracking import CueTracker
from servo.tracking.cues import TEMPLATE_MIN_NCC, TEMPLATE_UPDATE_FRAMES
from servo.tracking.tracker import LOST_COLOUR_SURE, LOST_FRAMES, REACQUIRE_COLOUR, RENEW_COLOUR
from servo.tracking.window import Window

from .conftest import H, W, compose, frame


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


def _track_still(tracker, img, frames, t0=0.04):
    for k in range(frames):
        track = tracker.update(frame(img, t0 + 0.04 * k))
    return track


@pytest.mark.parametrize("method", ["RF", "AF", "ssd"])
def test_the_ssd_template_is_renewed_after_25_frames(scene, method):
    """The target dims by 20 % (the SSD, unlike NCC, is not gain-invariant): the
    template is the first appearance for 24 frames, the new one after the 25th."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker(method)
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 41, 41), 2.0))
    first = tracker.ssd.template.copy()
    dimmer = compose(bg, (p * 0.8).round().astype(np.uint8), c0)
    _track_still(tracker, dimmer, TEMPLATE_UPDATE_FRAMES - 1)
    assert np.array_equal(tracker.ssd.template, first)
    assert tracker.update(frame(dimmer, 1.0)).status is TrackStatus.OK
    target = Window.around((120.5, 120.5), (41, 41), W, H)  # the detection's window
    grey = cv2.cvtColor(dimmer, cv2.COLOR_RGB2GRAY).astype(np.float32)
    assert np.array_equal(tracker.ssd.template, grey[target.slices])
    tracker.update(frame(dimmer, 1.04))
    assert tracker.ssd.score < 1e-2  # the new template matches exactly


def test_the_ssd_template_is_not_renewed_from_an_occluded_target(scene):
    """At the cycle's end a grey occluder hides 30 % of the target: its colour fills
    the patch less than RENEW_COLOUR of the first time, so the template is kept, though
    the patch would pass the SSD cue's own correlation check."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 41, 41), 2.0))
    first = tracker.ssd.template.copy()
    _track_still(tracker, compose(bg, p, c0), TEMPLATE_UPDATE_FRAMES - 1)
    occluded = compose(bg, p, c0)
    occluded[100:141, 100:112] = (110, 110, 150)
    assert tracker.update(frame(occluded, 1.0)).status is TrackStatus.OK
    box = tracker.ssd.box_at(tracker.ssd.peak, W, H)
    assert tracker._colour_support(occluded, box) / tracker._support0 < RENEW_COLOUR
    grey = cv2.cvtColor(occluded, cv2.COLOR_RGB2GRAY).astype(np.float32)
    ncc = cv2.matchTemplate(grey[box.slices], first, cv2.TM_CCOEFF_NORMED)[0, 0]
    assert ncc >= TEMPLATE_MIN_NCC
    assert np.array_equal(tracker.ssd.template, first)


def test_a_reacquired_target_gets_its_first_template_back(scene):
    """[004 §4.4.2]: once the target is located a template is initialised; the recovery
    verified it against the first appearance, so the SSD cue starts from that again."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 41, 41), 2.0))
    first = tracker.ssd.template.copy()
    dimmer = compose(bg, (p * 0.8).round().astype(np.uint8), c0)
    _track_still(tracker, dimmer, TEMPLATE_UPDATE_FRAMES)
    assert not np.array_equal(tracker.ssd.template, first)
    _lose(tracker, bg, p, c0)
    track = tracker.update(frame(compose(bg, p, np.array([230.0, 90.0])), 2.0))
    assert track.status is TrackStatus.REACQUIRED
    assert np.array_equal(tracker.ssd.template, first) and tracker.ssd.frames == 0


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
    with pytest.raises(ConfigError, match="colour_fill"):
        CueTracker("RF", colour_fill=float("nan"))


@pytest.mark.parametrize("fill", [0.0, 0.5])
def test_colour_fill_approves_the_label_between_the_targets_bands(scene, fill):
    """The patch's white band (rows 13-19 of 41) is not the target's colour: response
    fusion's colour approval has it only with the gaps closed."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    img = compose(bg, p, c0)
    tracker = CueTracker("RF", colour_fill=fill)
    tracker.start(frame(img), Detection("t", (100, 100, 41, 41), 2.0))
    tracker.update(frame(img, 0.04))
    win = tracker.attention
    colour = tracker.approvals[0]
    u0, v0 = 100 - win.u0, 100 - win.v0  # the patch's top-left corner in the window
    band = colour[v0 + 14 : v0 + 19, u0 + 4 : u0 + 37]  # the band, off its noisy rims
    outside = np.ones(colour.shape, bool)
    outside[v0 : v0 + 41, u0 : u0 + 41] = False
    if fill:
        assert band.mean() > 0.95
    else:
        assert band.mean() < 0.2
    assert colour[outside].mean() < 0.02  # nothing of the background, filled or not


def test_a_same_coloured_look_alike_in_the_targets_place_is_a_loss(scene):
    """The target swapped in place for one of the same print and red, grey where it is
    yellow: the red fills the window and the pattern correlates, but the colour mix
    would not pass reacquisition (REACQUIRE_COLOUR), so the track is LOST within
    LOST_FRAMES frames instead of following the look-alike."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 41, 41), 2.0))
    for k in range(1, 6):
        assert tracker.update(frame(compose(bg, p, c0), 0.04 * k)).status is TrackStatus.OK
    look_alike = p.copy()
    look_alike[(p[..., 0] > 200) & (p[..., 1] > 160) & (p[..., 2] < 100)] = (190, 190, 190)
    ncc, colour = tracker._likeness(compose(bg, look_alike, c0), _gray(bg, look_alike, c0), c0)
    assert ncc > 0.6 and colour < REACQUIRE_COLOUR  # the pattern alone would not tell
    # weak even while the correlation filter (which sees mostly shape) is sure of it
    assert colour < LOST_COLOUR_SURE
    statuses = [
        tracker.update(frame(compose(bg, look_alike, c0), 0.3 + 0.04 * k)).status
        for k in range(LOST_FRAMES)
    ]
    assert statuses[-1] is TrackStatus.LOST


def _gray(bg, p, c):
    return cv2.cvtColor(compose(bg, p, c), cv2.COLOR_RGB2GRAY)  # uint8, as update() gives it


def test_the_colour_reference_follows_a_slow_change_of_the_targets_colours(scene):
    """The target's yellow turns slowly to orange over 150 frames (as its colour mix
    changes when it is approached): by the end it no longer passes as its first
    appearance, yet the track is never LOST — the colour reference was renewed on its
    cycle (the same change in 30 frames is a loss: the look-alike test's case)."""
    bg, p = scene
    c0 = np.array([120.0, 120.0])
    yellow = (p[..., 0] > 200) & (p[..., 1] > 160) & (p[..., 2] < 100)

    def at(k):
        q = p.copy()
        q[yellow, 1] = np.clip(p[yellow, 1].astype(int) - k // 2, 0, 255)  # green fades
        return q

    tracker = CueTracker("RF")
    tracker.start(frame(compose(bg, p, c0)), Detection("t", (100, 100, 41, 41), 2.0))
    for k in range(1, 150):
        img = compose(bg, at(k), c0)
        assert tracker.update(frame(img, 0.04 * k)).status is TrackStatus.OK, k
    _, to_first = tracker._likeness(img, _gray(bg, at(149), c0), c0)
    assert to_first < REACQUIRE_COLOUR  # what the reference had to follow
