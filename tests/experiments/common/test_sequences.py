"""Stretches of motion clips, their measures and the sets they are sorted into."""

from __future__ import annotations

import numpy as np

from experiments.common import sequences as seq


def test_the_sets_are_sorted_by_measured_speed_and_self_occlusion():
    measures = {
        "slow, seen": {"speed": 0.1, "hidden": 5.0},
        "slow, hidden": {"speed": 0.1, "hidden": 40.0},
        "fast, seen": {"speed": 0.4, "hidden": 0.0},
        "fast, hidden": {"speed": 0.4, "hidden": 15.0},  # at the threshold: occluded
        "at the speed": {"speed": 0.2, "hidden": 20.0},
    }
    sets = seq.assign_sets(measures, slow_mps=0.2, occluded_pct=15.0)
    assert sets == {
        "easy": ["slow, seen"],
        "hard": ["fast, hidden", "at the speed"],
        "other": ["slow, hidden", "fast, seen"],
    }
    assert "other" not in seq.assign_sets({"x": {"speed": 0.0, "hidden": 0.0}}, 0.2, 15.0)
    assert "0.2 m/s" in seq.SETS_RULE.format(slow=0.2, occluded=15)


def test_the_candidate_stretches_cover_each_clip_and_drop_a_stub():
    names = seq.candidate_stretches({"a": 250, "b": 219, "c": 12}, span=100)
    # a: 0-99, 100-199, 200-249 (50 frames); b's last 19 frames are less than MIN_STRETCH
    assert seq.MIN_STRETCH == 20
    assert names == ["a", "a@100", "a@200", "b", "b@100", "c"]  # a clip shorter than it: once


def test_a_walk_is_played_in_place_and_a_dance_where_it_moves():
    from envs.motion import MotionClip

    q = np.zeros((5, 10))
    q[:, 0] = np.linspace(0.0, 4.0, 5)  # walks 4 m along x
    q[:, 2] = 1.0 + 0.05 * np.arange(5)  # and bobs
    walk = seq.played(seq.IN_PLACE[0], MotionClip("walk", q, 20.0))
    assert np.allclose(walk[:, :2], 0.0) and np.array_equal(walk[:, 2:], q[:, 2:])
    dance = seq.played("lambada", MotionClip("lambada", q, 20.0))
    assert np.allclose(dance[:, 0], np.linspace(-2.0, 2.0, 5))  # centred, still moving


def test_a_stretch_tracked_at_another_rate_spans_the_same_motion():
    assert seq.at_rate(100, 100, 20.0) == (100, 100)
    assert seq.at_rate(100, 50, 10.0) == (50, 100)  # half the frames, the same 5 s
    assert seq.at_rate(300, 33, 6.67) == (100, 99)


def test_a_limb_counts_as_hidden_when_the_points_leave_it_unseen():
    from envs.capture import CaptureStudio
    from servo.human.constrained.limb_icp import MIN_LIMB_POINTS, UpperBody

    studio = CaptureStudio()
    model, q = studio.body_model(), studio.model.qpos0.copy()
    studio.close()
    body, R, p = UpperBody.of_body(model, q)
    ends, radius = body.capsules_world(R, p), body.capsule_radius
    rng = np.random.default_rng(0)
    points, limb = [], []
    for (a, b), r, i in zip(ends, radius, body.capsule_limb, strict=True):
        t = rng.uniform(0.0, 1.0, (200, 1))
        d = rng.normal(size=(200, 3))
        d -= (d @ (b - a))[:, None] * (b - a) / max(float((b - a) @ (b - a)), 1e-12)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        points.append(a + t * (b - a) + r * d)  # on each capsule's side
        limb.append(np.full(200, i))
    points, limb = np.concatenate(points), np.concatenate(limb)
    assert seq.hidden_limbs(model, q, points) == 0  # every limb seen
    few = np.flatnonzero(limb == 3)[MIN_LIMB_POINTS - 1 :]  # the fourth limb keeps 14 points
    assert seq.hidden_limbs(model, q, np.delete(points, few, axis=0)) == 1
    assert seq.hidden_limbs(model, q, points[limb == 0]) >= 4  # the torso's alone: the arms unseen
    assert seq.hidden_limbs(model, q, np.zeros((0, 3))) == len(body.limb_names)
