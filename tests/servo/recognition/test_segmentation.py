"""Tightening a window onto the object it partly covers (servo.recognition.segmentation)."""

import cv2
import numpy as np
import pytest

from servo.errors import ConfigError
from servo.recognition.segmentation import tighten_window


def iou(a, b) -> float:
    au, av, aw, ah = a
    bu, bv, bw, bh = b
    iw = max(0.0, min(au + aw, bu + bw) - max(au, bu))
    ih = max(0.0, min(av + ah, bv + bh) - max(av, bv))
    return iw * ih / (aw * ah + bw * bh - iw * ih)


def scene(seed: int = 0) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """(240, 320, 3) a turned two-coloured package with a printed band on a blue and
    white chequered cloth, and the package's bounding box (u, v, w, h) [px]."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:240, 0:320]
    cloth = ((u // 24 + v // 24) % 2).astype(bool)
    image = np.where(cloth[..., None], [235, 240, 245], [170, 190, 225]).astype(np.uint8)
    image = np.ascontiguousarray(image)
    box = cv2.boxPoints(((110.0, 135.0), (110.0, 70.0), -35.0))  # (4, 2) corners
    cv2.fillConvexPoly(image, np.round(box).astype(np.int32), (225, 180, 40))  # yellow
    side = np.array([box[0], box[1], (box[1] + box[2]) / 2, (box[0] + box[3]) / 2])
    cv2.fillConvexPoly(image, np.round(side).astype(np.int32), (170, 30, 30))  # red half
    cv2.putText(image, "RICE", (85, 140), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (20, 20, 20), 2)
    noisy = image.astype(float) + rng.normal(0.0, 3.0, image.shape)
    lo, hi = box.min(axis=0), box.max(axis=0)
    return np.clip(noisy, 0, 255).astype(np.uint8), (lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1])


def test_a_window_on_part_of_the_object_grows_to_its_box():
    image, truth = scene()
    # a window of attention on a part of the package that shows its colours, as a
    # colour cue holds (the object's colours are learnt from the window)
    u, v, w, h = truth
    window = (u + 0.35 * w, v + 0.3 * h, 0.4 * w, 0.45 * h)
    assert iou(window, truth) < 0.25
    found = tighten_window(image, window)
    assert found is not None
    assert iou(found, truth) > 0.9
    assert np.allclose(found, truth, atol=3.0)


def test_a_tight_window_stays_tight():
    image, truth = scene(1)
    found = tighten_window(image, truth)
    assert found is not None and iou(found, truth) > 0.9


def test_bad_input_is_named():
    image, truth = scene()
    with pytest.raises(ConfigError, match="image"):
        tighten_window(image[..., 0], truth)
    with pytest.raises(ConfigError, match="window"):
        tighten_window(image, (10.0, 10.0, 0.0, 5.0))
    with pytest.raises(ConfigError, match="window"):
        tighten_window(image, (np.nan, 10.0, 5.0, 5.0))
    with pytest.raises(ConfigError, match="grow"):
        tighten_window(image, truth, grow=0.5)
