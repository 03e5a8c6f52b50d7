"""Rendered recognition scenes: ground-truth boxes and visibility agree with the pixels."""

from __future__ import annotations

import numpy as np
import pytest

from envs.tasks.recognition import render_recognition_scenes
from servo.errors import ConfigError

pytestmark = pytest.mark.render


@pytest.fixture(scope="module")
def scenes():
    return render_recognition_scenes(12, seed=5, distance_m=(0.5, 1.5), keep_segmentation=True)


def test_boxes_frame_the_pixels_of_well_visible_props(scenes):
    checked = 0
    for i, seg in enumerate(scenes.segmentation):
        for k, prop in enumerate(scenes.props):
            if prop not in scenes.boxes[i]:
                assert not np.any(seg == k)  # absent or behind the camera: not seen
                continue
            if scenes.visible[i][prop] < 0.95:
                continue
            vs, us = np.nonzero(seg == k)
            seen = np.array([us.min(), vs.min(), us.max() + 1, vs.max() + 1], float)
            u0, v0, w, h = scenes.boxes[i][prop]
            box = np.array([u0, v0, u0 + w, v0 + h])
            # edges within 1.5 px (pixel quantisation) or 5 % of the size
            np.testing.assert_allclose(seen, box, atol=max(1.5, 0.05 * max(w, h)), err_msg=prop)
            checked += 1
    assert checked >= 5


def test_visible_share_drops_for_hidden_props(scenes):
    shares = [v for vis in scenes.visible for v in vis.values()]
    assert all(0.0 <= v <= 1.0 for v in shares)
    assert max(shares) > 0.9 and min(shares) < 0.6  # some props hide others or leave the image


def test_same_seed_same_scenes_other_seed_other_scenes(scenes):
    again = render_recognition_scenes(2, seed=5, distance_m=(0.5, 1.5))
    np.testing.assert_array_equal(again.images, scenes.images[:2])
    other = render_recognition_scenes(1, seed=6, distance_m=(0.5, 1.5))
    assert np.abs(other.images[0].astype(int) - scenes.images[0]).mean() > 5


def test_bad_arguments_are_named():
    with pytest.raises(ConfigError, match="distance_m"):
        render_recognition_scenes(1, 0, distance_m=(2.0, 1.0))
    with pytest.raises(Exception, match="teapot"):
        render_recognition_scenes(1, 0, props=("teapot",))
