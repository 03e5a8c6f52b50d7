"""The correlation filter: it finds a moved target, follows its scale, says when the target
is gone, finds it again anywhere in the image, and votes for it as a cue."""

import cv2
import numpy as np
import pytest

from servo.errors import ConfigError
from servo.interfaces import Detection, TrackStatus
from servo.tracking import CueTracker
from servo.tracking.correlation import (
    LEARN_CONFIDENCE,
    TRUST_CONFIDENCE,
    CorrelationCue,
    CorrelationFilter,
    patch_features,
)
from servo.tracking.window import Window

from .conftest import background, compose, frame, patch


def _grey(img: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY).astype(np.float32)


@pytest.fixture
def scene():
    rng = np.random.default_rng(3)
    return background(rng), patch(rng)


def _started(bg, p, centre) -> CorrelationFilter:
    img = compose(bg, p, centre)
    s = p.shape[0]
    cf = CorrelationFilter()
    cf.start(img, (centre[0] - s / 2, centre[1] - s / 2, s, s))
    return cf


def test_the_orientation_channels_do_not_change_with_the_light():
    rng = np.random.default_rng(0)
    img = rng.integers(40, 120, size=(48, 64, 3)).astype(np.uint8)
    dark = (img * 0.5).astype(np.uint8)
    a = patch_features(_grey(img), img)
    b = patch_features(_grey(dark), dark)
    assert a.shape == (12, 16, 12)
    # each cell's histogram is normalised by its neighbourhood's gradient energy: at half
    # the light the histograms differ by the 8-bit rounding, not by half
    assert np.abs(a[..., :9] - b[..., :9]).mean() < 0.25 * np.abs(a[..., :9]).mean()


@pytest.mark.parametrize("shift", [(7.0, -4.0), (-12.0, 9.0), (0.0, 0.0)])
def test_the_filter_finds_the_moved_target(scene, shift):
    bg, p = scene
    start = np.array([150.0, 110.0])
    cf = _started(bg, p, start)
    moved = start + shift
    img = compose(bg, p, moved)
    result = cf.locate(img, start)
    # within about half a feature cell (5 px here) of the truth; the start is up to 15 px off
    assert np.linalg.norm(result.centre - moved) < 0.6 * result.px_per_cell.max()
    assert cf.confidence(result) > LEARN_CONFIDENCE  # it would be learnt


def test_the_scale_filter_follows_a_growing_target(scene):
    bg, p = scene
    centre = np.array([160.0, 120.0])
    cf = _started(bg, p, centre)
    for k in range(1, 16):  # 1 % a frame: 16 % in all
        size = int(round(p.shape[0] * 1.01**k)) | 1
        img = compose(bg, cv2.resize(p, (size, size), interpolation=cv2.INTER_LINEAR), centre)
        result = cf.locate(img, centre)
        cf.learn(img, result)
    assert cf.size[0] / p.shape[0] == pytest.approx(size / p.shape[0], rel=0.06)
    assert cf.size[0] / p.shape[0] > 1.08  # it grew (a filter without scale stays at 1)


def test_a_vanished_target_leaves_the_filter_unsure_and_it_stops_learning(scene):
    bg, p = scene
    centre = np.array([150.0, 110.0])
    cf = _started(bg, p, centre)
    img = compose(bg, p, centre)
    cf.learn(img, cf.locate(img, centre))
    model = cf._model_x.copy()
    result = cf.locate(bg, centre)  # the target is gone
    assert cf.confidence(result) < TRUST_CONFIDENCE
    cf.learn(bg, result)
    np.testing.assert_array_equal(cf._model_x, model)  # the background was not learnt


def test_the_search_finds_the_target_anywhere_in_the_image(scene):
    bg, p = scene
    cf = _started(bg, p, (80.0, 70.0))
    far = np.array([250.0, 180.0])
    img = compose(bg, p, far)
    found = cf.search(img, cf.search_grid(img.shape[:2]))
    assert np.linalg.norm(found.centre - far) < 0.6 * found.px_per_cell.max()
    assert cf.confidence(found) > LEARN_CONFIDENCE  # sure enough to be taken as found


def test_the_cue_approves_of_a_small_lobe_on_the_target(scene):
    bg, p = scene
    start = np.array([150.0, 110.0])
    img0 = compose(bg, p, start)
    cue = CorrelationCue()
    target = Window.around(start, (p.shape[0], p.shape[0]), img0.shape[1], img0.shape[0])
    cue.train(img0, target, _grey(img0))
    moved = start + (5.0, 3.0)
    img = compose(bg, p, moved)
    window = Window.around(start, (90, 90), img.shape[1], img.shape[0])
    response = cue.response(img, _grey(img), None, window, start, np.zeros(2))
    assert response.shape == window.shape and response.max() > 200.0
    vs, us = np.nonzero(response > 127.5)
    approved = np.column_stack([us + window.u0, vs + window.v0])
    assert np.linalg.norm(approved.mean(axis=0) - moved) < 2.5
    assert np.linalg.norm(approved - moved, axis=1).max() < 6.0  # a lobe, not the patch
    # the background alone: nothing approved
    nothing = cue.response(bg, _grey(bg), None, window, start, np.zeros(2))
    assert not (nothing > 127.5).any()


def test_response_fusion_keeps_a_grey_target_on_grey_clutter_with_the_filter():
    """A grey print on grey clutter of the same mean (OTB Deer's case): the colour cue has
    nothing to tell them apart and the paper's four cues lose the target as it circles;
    with the correlation filter voting, response fusion follows it and never says LOST."""
    rng = np.random.default_rng(1)
    bg = cv2.resize(rng.integers(70, 150, (60, 80)).astype(np.uint8), (320, 240),
                    interpolation=cv2.INTER_NEAREST)  # fmt: skip
    bg = cv2.GaussianBlur(bg, (3, 3), 0)
    target = cv2.resize(rng.integers(40, 180, (10, 10)).astype(np.uint8), (40, 40))

    def image(c):
        img = bg.copy()
        u0, v0 = int(round(c[0] - 20)), int(round(c[1] - 20))
        img[v0 : v0 + 40, u0 : u0 + 40] = target
        return np.repeat(img[..., None], 3, axis=2)

    path = [np.array([160 + 70 * np.cos(0.15 * k), 120 + 50 * np.sin(0.15 * k)]) for k in range(60)]
    errors = {}
    for correlation in (True, False):
        tracker = CueTracker("RF", correlation=correlation)
        box = (path[0][0] - 20, path[0][1] - 20, 40, 40)
        tracker.start(frame(image(path[0])), Detection("target", box, 2.0))
        e = []
        for k in range(1, 60):
            track = tracker.update(frame(image(path[k]), 0.04 * k))
            lost = track.status is TrackStatus.LOST
            e.append(np.inf if lost else np.linalg.norm(track.position - path[k]))
        errors[correlation] = np.array(e)
    assert np.all(errors[True] < 6.0)  # every frame OK and on the target
    assert np.isinf(errors[False]).sum() > 10  # the paper's cues alone lose it


def test_a_loose_first_box_stays_loose_with_the_filters_size_not_with_the_colours(scene):
    """Started on a box half as large again as the target (a vision detector's loose box):
    the filter's scale follows that box; the colour's extent (``size_from="colour"``, what
    the fetch mission reads its distance from) comes back to the target's own size."""
    bg, p = scene
    centre = np.array([150.0, 110.0])
    img = compose(bg, p, centre)
    s = p.shape[0]
    loose = (centre[0] - 0.75 * s, centre[1] - 0.75 * s, 1.5 * s, 1.5 * s)
    sizes = {}
    for size_from in ("correlation", "colour"):
        tracker = CueTracker("RF", size_from=size_from)
        tracker.start(frame(img), Detection("target", loose, 2.0))
        for k in range(1, 30):
            assert tracker.update(frame(img, 0.04 * k)).status is TrackStatus.OK
        sizes[size_from] = tracker.size / s
    assert np.all(sizes["correlation"] > 1.3)
    assert np.all(np.abs(sizes["colour"] - 1.0) < 0.2)
    with pytest.raises(ConfigError, match="size_from"):
        CueTracker("RF", size_from="detector")
