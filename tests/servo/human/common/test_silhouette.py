"""Background subtraction with shadow suppression [001 §4] on synthetic images."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.human.common import BackgroundConfig, BackgroundModel

H, W = 120, 160


def _scene(rng):
    """A textured background, 5 noisy frames of it, and a frame with a person and a shadow."""
    base = rng.uniform(40, 220, (H // 8, W // 8, 3))
    base = np.kron(base, np.ones((8, 8, 1)))  # 8x8 blocks of colour
    frames = np.clip(base + rng.normal(0, 2.0, (5, H, W, 3)), 0, 255).astype(np.uint8)
    img = base.copy()
    person = np.zeros((H, W), dtype=bool)
    person[30:100, 60:90] = True
    shadow = np.zeros((H, W), dtype=bool)
    shadow[95:115, 90:150] = True  # cast on the floor beside the person
    img[shadow] *= 0.6  # darker, the same colour
    img[person] = (200, 60, 40)
    img = np.clip(img + rng.normal(0, 2.0, img.shape), 0, 255).astype(np.uint8)
    return frames, img, person, shadow & ~person


def test_the_person_is_cut_out_and_its_shadow_is_not(rng):
    frames, img, person, shadow = _scene(rng)
    model = BackgroundModel(frames)
    fg, shadow_found = model.classify(img)
    assert shadow_found[shadow].mean() > 0.98  # recognised as shadow ...
    mask = model.segment(img)
    iou = (mask & person).sum() / (mask | person).sum()
    assert iou > 0.97
    assert mask[shadow].mean() < 0.01  # ... and left out of the silhouette
    # without the hue-angle rule the shadow would be foreground
    no_rule = BackgroundModel(frames, BackgroundConfig(shadow_angle_deg=1e-6))
    assert no_rule.segment(img)[shadow].mean() > 0.9


def test_a_darker_object_of_another_colour_is_no_shadow(rng):
    frames, img, _, shadow = _scene(rng)
    tinted = img.copy()
    tinted[shadow] = (tinted[shadow] * np.array([0.3, 0.6, 0.9])).astype(np.uint8)
    mask = BackgroundModel(frames).segment(tinted)
    assert mask[shadow].mean() > 0.9


def test_small_blobs_go_and_largest_only_keeps_the_person(rng):
    frames, img, person, _ = _scene(rng)
    speck = img.copy()
    speck[5:9, 5:9] = (250, 250, 20)  # 16 px: below min_blob_px
    speck[5:25, 120:150] = (20, 250, 250)  # 600 px: another blob
    mask = BackgroundModel(frames).segment(speck)
    assert not mask[5:9, 5:9].any() and mask[5:25, 120:150].mean() > 0.9
    only = BackgroundModel(frames, BackgroundConfig(largest_only=True)).segment(speck)
    assert not only[5:25, 120:150].any()
    assert (only & person).sum() / (only | person).sum() > 0.97


def test_bad_input_is_named(rng):
    frames, img, _, _ = _scene(rng)
    model = BackgroundModel(frames)
    with pytest.raises(ConfigError, match="like the background"):
        model.segment(img[:60])
    with pytest.raises(ConfigError, match="uint8 RGB"):
        model.segment(img.astype(np.float32))
    with pytest.raises(ConfigError, match="uint8 RGB"):
        BackgroundModel(frames[..., 0])
    with pytest.raises(ConfigError, match="thresholds"):
        BackgroundConfig(shadow_brightness=(0.9, 0.5))
