"""The 42-DOF twist model of [003 §IV-B]."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.human.apf.twist_skeleton import LEAF_SEGMENTS, SEGMENT_NAMES, skeleton_from_body


@pytest.fixture(scope="module")
def skeleton(humanoid):
    model, q = humanoid
    sk, _ = skeleton_from_body(model, q, ("lradius", "lwrist", "rfoot", "head"))
    return sk


def test_the_model_has_15_segments_and_42_dof(skeleton):
    assert skeleton.segment_names == SEGMENT_NAMES and len(SEGMENT_NAMES) == 15
    assert skeleton.n_state == 42 and len(skeleton.dof_axis) == 39
    per_joint = np.bincount(skeleton.dof_segment[3:], minlength=15)
    two = {"lhand", "rhand", "lcalf", "rcalf", "lfoot", "rfoot"}  # wrists, knees, ankles
    for name, count in zip(SEGMENT_NAMES, per_joint, strict=True):
        expected = 0 if name == "pelvis" else 2 if name in two else 3
        assert count == expected, name
    assert set(LEAF_SEGMENTS) == {"head", "lhand", "rhand", "lfoot", "rfoot"}
    assert np.allclose(np.linalg.norm(skeleton.dof_axis, axis=1), 1.0)


def test_the_zero_state_is_the_template(skeleton):
    R, p = skeleton.transforms(np.zeros(42))
    assert np.allclose(R, np.eye(3)) and np.allclose(p, 0.0)
    assert np.allclose(skeleton.landmarks(np.zeros(42)), skeleton.landmarks_m)


def test_a_joint_rotation_moves_only_its_descendants_about_its_joint(skeleton):
    elbow = 6 + np.flatnonzero(skeleton.dof_segment[3:] == skeleton.segment("lforearm"))[0]
    chi = np.zeros(42)
    chi[elbow] = 0.7
    R, p = skeleton.transforms(chi)
    moved = ~np.all(np.isclose(R[0], np.eye(3)), axis=(1, 2)) | ~np.all(np.isclose(p[0], 0), 1)
    names = {skeleton.segment_names[s] for s in np.flatnonzero(moved)}
    assert names == {"lforearm", "lhand"}
    s = skeleton.segment("lforearm")
    J = skeleton.joint_m[s]
    assert np.allclose(R[0, s] @ J + p[0, s], J)  # the elbow stays put
    assert np.isclose(np.degrees(np.arccos((np.trace(R[0, s]) - 1) / 2)), np.degrees(0.7))


def test_affects_is_the_set_of_segments_each_element_moves(skeleton):
    rng = np.random.default_rng(3)
    base = rng.normal(scale=0.3, size=42)
    R0, p0 = skeleton.transforms(base)
    for k in range(42):
        chi = base.copy()
        chi[k] += 0.2
        R, p = skeleton.transforms(chi)
        changed = ~np.all(np.isclose(R[0], R0[0]), axis=(1, 2)) | ~np.all(
            np.isclose(p[0], p0[0]), axis=1
        )
        assert np.array_equal(changed, skeleton.affects[:, k]), k


def test_batched_states_match_single_ones(skeleton):
    chi = np.random.default_rng(4).normal(scale=0.4, size=(5, 42))
    R, p = skeleton.transforms(chi)
    for n in range(5):
        Rn, pn = skeleton.transforms(chi[n])
        assert np.allclose(R[n], Rn[0]) and np.allclose(p[n], pn[0])
    assert np.allclose(np.einsum("nsij,nskj->nsik", R, R), np.eye(3))  # rotations


def test_a_rebased_skeleton_holds_the_global_rotation(skeleton):
    """Folding the three global angles into the root base moves no segment; a turn
    about a world axis after the fold is that one angle alone, even where the fixed
    angles are in gimbal lock (90 degrees about the middle axis)."""
    chi = np.random.default_rng(6).normal(scale=0.3, size=42)
    chi[4] = np.pi / 2  # x and z turn about the same world axis here
    R, p = skeleton.transforms(chi)
    assert np.allclose(skeleton.global_rotation(chi), R[0, 0])  # the root has no joint
    rebased = skeleton.rebased(chi)
    folded = chi.copy()
    folded[3:6] = 0.0
    R2, p2 = rebased.transforms(folded)
    assert np.allclose(R2, R, atol=1e-12) and np.allclose(p2, p, atol=1e-12)
    turned = folded.copy()
    turned[3 + 2] = 0.2  # about the world z axis through the root joint
    R3, p3 = rebased.transforms(turned)
    c, s = np.cos(0.2), np.sin(0.2)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    J = skeleton.dof_point_m[0] + chi[:3]  # the root joint, moved by the translation
    assert np.allclose(R3, Rz @ R, atol=1e-12)
    assert np.allclose(p3, (p - J) @ Rz.T + J, atol=1e-12)
    twice = rebased.rebased(turned)
    assert np.allclose(twice.transforms(folded)[0], R3, atol=1e-12)


def test_bad_states_are_refused(skeleton):
    with pytest.raises(ConfigError, match=r"\(42,\)"):
        skeleton.transforms(np.zeros(41))
    with pytest.raises(ConfigError, match="non-finite"):
        skeleton.transforms(np.full(42, np.nan))
    with pytest.raises(ConfigError, match="unknown segment 'tail'"):
        skeleton.segment("tail")
