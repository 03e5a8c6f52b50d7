"""Known occluders: the line-of-sight test against oriented boxes."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.boxes import OrientedBox, segments_blocked
from servo.geometry.se3 import so3_exp, transform


def _brute_force(points: np.ndarray, box: OrientedBox, samples: int = 4000) -> np.ndarray:
    """Sample each segment densely and test the samples against the box."""
    s = np.linspace(0.0, 1.0, samples)
    Tinv = np.linalg.inv(box.T_frame_box)
    out = []
    for p in points:
        q = s[:, None] * p  # (S, 3) along the segment from the origin
        local = q @ Tinv[:3, :3].T + Tinv[:3, 3]
        out.append(bool(np.any(np.all(np.abs(local) <= box.half_size_m, axis=1))))
    return np.array(out)


def test_matches_a_dense_sampling_of_the_segments(rng):
    for _ in range(5):
        R = so3_exp(rng.normal(size=3))
        box = OrientedBox(transform(R, rng.uniform([-0.1, -0.1, 0.3], [0.1, 0.1, 0.6])),
                          rng.uniform(0.02, 0.08, 3))  # fmt: skip
        points = rng.uniform([-0.3, -0.3, 0.1], [0.3, 0.3, 1.0], (300, 3))
        got = segments_blocked(points, [box])
        want = _brute_force(points, box)
        # dense sampling can miss a corner the segment only grazes: allow a few
        assert np.mean(got == want) > 0.99
        assert got.sum() > 10 and (~got).sum() > 10  # both cases were exercised


def test_in_front_behind_inside_and_axis_parallel():
    box = OrientedBox(transform(np.eye(3), [0.0, 0.0, 0.5]), np.array([0.05, 0.05, 0.05]))
    points = np.array(
        [
            [0.0, 0.0, 1.0],  # behind the box on the optical axis: hidden
            [0.0, 0.0, 0.3],  # in front of the box: seen
            [0.0, 0.0, 0.5],  # inside: hidden
            [0.2, 0.0, 1.0],  # beside it: seen
            [0.0, 0.2, 0.6],  # in the plane x = 0 (parallel to two faces), beside the box: seen
        ]
    )
    assert segments_blocked(points, [box]).tolist() == [True, False, True, False, False]
    # several boxes: any one blocks; none: nothing blocked
    beside = OrientedBox(transform(np.eye(3), [0.1, 0.0, 0.5]), np.array([0.02, 0.02, 0.02]))
    assert segments_blocked(points, [box, beside]).tolist() == [True, False, True, True, False]
    assert not segments_blocked(points, []).any()


def test_the_cameras_own_housing_blocks_nothing():
    """A box round the camera centre (the hand camera's housing) hides nothing the camera
    looks at; the box in front of it still does."""
    housing = OrientedBox(transform(np.eye(3), [0.0, 0.01, -0.01]), np.array([0.02, 0.02, 0.02]))
    box = OrientedBox(transform(np.eye(3), [0.0, 0.0, 0.5]), np.array([0.05, 0.05, 0.05]))
    points = np.array([[0.0, 0.0, 1.0], [0.2, 0.0, 1.0], [0.0, 0.0, 0.005]])
    assert segments_blocked(points, [housing]).tolist() == [False, False, False]
    assert segments_blocked(points, [housing, box]).tolist() == [True, False, False]


def test_moved_box_is_the_same_box_in_another_frame(rng):
    box = OrientedBox(transform(so3_exp(rng.normal(size=3)), [0.0, 0.1, 0.5]), np.full(3, 0.04))
    T_new = transform(so3_exp(rng.normal(size=3)), rng.normal(size=3))
    points = rng.uniform(-0.5, 0.5, (200, 3)) + [0.0, 0.0, 0.6]
    # a point blocked seen from the origin stays blocked when both move alike:
    # here the camera moves too, so compare from the moved camera centre
    moved = box.moved(T_new)
    p_new = points @ T_new[:3, :3].T + T_new[:3, 3]
    c_new = T_new[:3, 3]
    shifted = OrientedBox(transform(moved.T_frame_box[:3, :3], moved.T_frame_box[:3, 3] - c_new),
                          moved.half_size_m)  # fmt: skip
    assert np.array_equal(
        segments_blocked(points, [box]), segments_blocked(p_new - c_new, [shifted])
    )


def test_bad_box_is_named():
    with pytest.raises(ConfigError, match="half_size_m"):
        OrientedBox(np.eye(4), np.array([0.1, 0.0, 0.1]))
    with pytest.raises(ConfigError, match="T_frame_box"):
        OrientedBox(np.full((4, 4), np.nan), np.ones(3))
