"""The 9-part, 22-DOF articulated model [000 §4.1]: kinematics, assembly, storage."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.human.sfs.articulated_model import (
    JOINTS,
    LIMBS,
    N_DOF,
    PARTS,
    TORSO,
    UNASSIGNED,
    Acquisition,
    ArticulatedModel,
    assemble_model,
    limb_slice,
)
from servo.human.sfs.csp import SurfacePoints

# a stick person at t0: joint centres and the far ends of the lower parts [m]
_JOINTS = {
    "lshoulder": (0.0, 0.2, 1.4), "lelbow": (0.0, 0.5, 1.4),
    "rshoulder": (0.0, -0.2, 1.4), "relbow": (0.0, -0.5, 1.4),
    "lhip": (0.0, 0.1, 0.9), "lknee": (0.0, 0.1, 0.5),
    "rhip": (0.0, -0.1, 0.9), "rknee": (0.0, -0.1, 0.5),
}  # fmt: skip
_ENDS = {2: (0.0, 0.8, 1.4), 4: (0.0, -0.8, 1.4), 6: (0.0, 0.1, 0.1), 8: (0.0, -0.1, 0.1)}


def _stick_points(rng, per_part=60):
    """(N, 3) points around the 9 parts' axes (2 cm off them) and their part labels (N,)."""
    pts, part = [], []
    torso = rng.uniform([-0.1, -0.15, 0.95], [0.1, 0.15, 1.35], (per_part * 4, 3))
    pts.append(torso)
    part += [TORSO] * len(torso)
    for j_prox, j_hinge, upper, lower in LIMBS:
        a, b, e = (np.array(v) for v in (_JOINTS[j_prox], _JOINTS[j_hinge], _ENDS[lower]))
        for p, (s, t) in ((upper, (a, b)), (lower, (b, e))):
            f = rng.uniform(0.1, 0.9, per_part)[:, None]
            pts.append(s + f * (t - s) + rng.normal(0, 0.02, (per_part, 3)))
            part += [p] * per_part
    return np.vstack(pts), np.array(part)


def _surface(points):
    n = len(points)
    return SurfacePoints(points, np.full((n, 3), 128.0), np.zeros(n), np.zeros(n, int),
                         np.ones((n, 4), bool), np.arange(n))  # fmt: skip


def _axes():
    # elbows bend about the vertical, knees about the lateral axis
    return np.array([[0, 0, 1.0], [0, 0, -1.0], [0, 1.0, 0], [0, 1.0, 0]])


@pytest.fixture
def stick(rng):
    points, part = _stick_points(rng)
    joints = np.array([_JOINTS[j] for j in JOINTS])
    return ArticulatedModel(_surface(points), part, joints, _axes()), points, part


def test_the_zero_pose_is_the_reference(stick):
    model, points, part = stick
    np.testing.assert_allclose(model.points_at(np.zeros(N_DOF)), points, atol=1e-12)
    np.testing.assert_allclose(model.joints_at(np.zeros(N_DOF)), model.joints, atol=1e-12)


def test_a_hinge_turns_only_its_lower_part_about_its_axis_through_the_joint(stick):
    model, points, part = stick
    x = np.zeros(N_DOF)
    x[limb_slice(0)[3]] = 0.7  # the left elbow
    moved = model.points_at(x)
    lower = part == 2
    np.testing.assert_allclose(moved[~lower], points[~lower], atol=1e-12)
    E, a = model.joints[JOINTS.index("lelbow")], model.hinge_axes[0]
    expected = (points[lower] - E) @ so3_exp(0.7 * a).T + E
    np.testing.assert_allclose(moved[lower], expected, atol=1e-12)
    assert np.max(np.linalg.norm(moved[lower] - points[lower], axis=1)) > 0.1
    np.testing.assert_allclose(model.joints_at(x), model.joints, atol=1e-12)


def test_a_shoulder_turn_carries_the_elbow_and_forearm_rigidly(stick):
    model, points, part = stick
    x = np.zeros(N_DOF)
    w = np.array([0.2, -0.4, 0.3])
    x[limb_slice(1)[:3]], x[limb_slice(1)[3]] = w, 0.5  # right shoulder and elbow
    moved = model.points_at(x)
    J, E = model.joints[JOINTS.index("rshoulder")], model.joints[JOINTS.index("relbow")]
    R = so3_exp(w)
    E_moved = R @ (E - J) + J
    np.testing.assert_allclose(model.joints_at(x)[JOINTS.index("relbow")], E_moved, atol=1e-12)
    fore = part == 4
    # the forearm: the elbow's hinge in the upper arm's turned frame
    expected = (points[fore] - E) @ (R @ so3_exp(0.5 * model.hinge_axes[1])).T + E_moved
    np.testing.assert_allclose(moved[fore], expected, atol=1e-12)
    others = ~np.isin(part, [3, 4])
    np.testing.assert_allclose(moved[others], points[others], atol=1e-12)


def test_the_torso_motion_moves_everything_rigidly_about_its_centre(stick, rng):
    model, points, part = stick
    x = np.zeros(N_DOF)
    x[:3], x[3:6] = (0.1, -0.05, 0.02), (0.0, 0.1, 0.6)
    x[limb_slice(2)] = (0.3, 0.0, 0.1, 0.8)  # a bent left leg rides along
    moved_zero_limbs = model.points_at(np.r_[x[:6], np.zeros(16)])
    D0 = np.linalg.norm(points[:, None] - points[None], axis=2)
    D1 = np.linalg.norm(moved_zero_limbs[:, None] - moved_zero_limbs[None], axis=2)
    np.testing.assert_allclose(D1, D0, atol=1e-12)
    T = model.part_transforms(x)
    np.testing.assert_allclose(T[TORSO][:3, :3] @ model.torso_centre + T[TORSO][:3, 3],
                               model.torso_centre + x[:3], atol=1e-12)  # fmt: skip
    # the hip moves with the torso; the shin keeps its length from the knee
    hip = T[TORSO][:3, :3] @ model.joints[JOINTS.index("lhip")] + T[TORSO][:3, 3]
    np.testing.assert_allclose(model.joints_at(x)[JOINTS.index("lhip")], hip, atol=1e-12)
    knee0, knee = model.joints[JOINTS.index("lknee")], model.joints_at(x)[JOINTS.index("lknee")]
    shin = part == 6
    np.testing.assert_allclose(
        np.linalg.norm(model.points_at(x)[shin] - knee, axis=1),
        np.linalg.norm(points[shin] - knee0, axis=1), atol=1e-12,
    )  # fmt: skip


def test_bad_poses_and_models_are_refused(stick):
    model, points, part = stick
    with pytest.raises(ConfigError, match="22"):
        model.points_at(np.zeros(21))
    with pytest.raises(ConfigError, match="finite"):
        model.joints_at(np.full(N_DOF, np.nan))
    no_shin = np.where(part == 8, UNASSIGNED, part)
    with pytest.raises(ConfigError, match="right shin"):
        ArticulatedModel(_surface(points), no_shin, model.joints, _axes())
    with pytest.raises(ConfigError, match="unit"):
        ArticulatedModel(_surface(points), part, model.joints, 2 * _axes())
    with pytest.raises(ConfigError, match="joints"):
        ArticulatedModel(_surface(points), part, model.joints[:7], _axes())


def test_a_saved_model_loads_back_and_a_broken_file_is_reported(stick, tmp_path):
    model, points, part = stick
    model.save(tmp_path / "model.npz")
    back = ArticulatedModel.load(tmp_path / "model.npz")
    x = np.linspace(-0.3, 0.3, N_DOF)
    np.testing.assert_allclose(back.points_at(x), model.points_at(x), atol=1e-12)
    np.testing.assert_array_equal(back.part, part)
    np.savez(tmp_path / "broken.npz", points=points)
    with pytest.raises(ConfigError, match="malformed"):
        ArticulatedModel.load(tmp_path / "broken.npz")
    with pytest.raises(ConfigError, match="does not exist"):
        ArticulatedModel.load(tmp_path / "absent.npz")


def _acquisitions(rng, points, part, neither_share=0.15):
    """Each joint's acquisition as articulated SFS would give it: the same surface seen
    again (2 mm of noise, another order), moving part 1, rest 0, a share of -1."""
    acq = {}
    for i, (j_prox, j_hinge, upper, lower) in enumerate(LIMBS):
        for j, moving in ((j_prox, (upper, lower)), (j_hinge, (lower,))):
            order = rng.permutation(len(points))
            labels = np.isin(part[order], moving).astype(int)
            labels[rng.random(len(order)) < neither_share] = -1
            axis = bend = None
            if j == j_hinge:
                axis = -_axes()[i]  # articulated SFS's axis sign is arbitrary
                bend = 0.9 * _axes()[i]  # the acquisition bent the hinge by +0.9 rad
            acq[j] = Acquisition(points[order] + rng.normal(0, 0.002, (len(order), 3)), labels,
                                 np.array(_JOINTS[j]) + 0.01, axis, bend)  # fmt: skip
    return acq


def test_the_model_is_assembled_from_the_joint_acquisitions(rng):
    points, part = _stick_points(rng, per_part=120)
    model = assemble_model(_surface(points), _acquisitions(rng, points, part))
    assigned = model.part != UNASSIGNED
    assert assigned.mean() > 0.97
    assert np.mean(model.part[assigned] == part[assigned]) > 0.97
    for p in range(len(PARTS)):  # every part found, mostly right
        assert np.mean(model.part[part == p] == p) > 0.9, PARTS[p]
    np.testing.assert_allclose(model.joints, np.array([_JOINTS[j] for j in JOINTS]) + 0.01)
    np.testing.assert_allclose(model.hinge_axes, _axes())  # flipped to the bend's sign


def test_assembly_needs_every_joint_and_the_hinge_axes(rng):
    points, part = _stick_points(rng)
    acq = _acquisitions(rng, points, part)
    with pytest.raises(ConfigError, match="rknee"):
        assemble_model(_surface(points), {j: a for j, a in acq.items() if j != "rknee"})
    a = acq["lelbow"]
    acq["lelbow"] = Acquisition(a.points, a.labels, a.joint, None, None)
    with pytest.raises(ConfigError, match="lelbow"):
        assemble_model(_surface(points), acq)
