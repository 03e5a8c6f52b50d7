"""Valid-pose features and SVM [002 §6] on a small synthetic body (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.human.constrained.pose_prior import (
    ValidPoseSvm,
    mirrored_rotations,
    negative_ranges,
    pose_features,
    random_poses,
)

PAIRS = ((None, "root"), ("root", "upper"), ("upper", "lower"))


def _quat_z(angle):
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]


def test_features_are_relative_orientations_free_of_heading(textured_arm):
    model = textured_arm[0]()
    q = np.array([0.3, -0.2, 1.0, *_quat_z(0.0), 0.4, -0.3, 0.9])
    f = pose_features(model, q, PAIRS)[0]
    assert np.allclose(f[:3], 0.0)  # upright torso
    # the shoulder's two hinges (y, then z) and the elbow (z) as rotation vectors
    shoulder = Rotation.from_euler("YZ", [0.4, -0.3])  # intrinsic: y first, then the new z
    assert np.allclose(f[3:6], shoulder.as_rotvec())
    assert np.allclose(f[6:], [0.0, 0.0, 0.9])
    # turning on the spot or moving does not change a pose's features; tilting does
    turned = q.copy()
    turned[:3] = (2.0, 1.0, 1.0)
    turned[3:7] = _quat_z(1.3)
    assert np.allclose(pose_features(model, turned, PAIRS), f)
    tilted = q.copy()
    tilted[3:7] = [math.cos(0.2), math.sin(0.2), 0.0, 0.0]
    assert np.isclose(np.linalg.norm(pose_features(model, tilted, PAIRS)[0, :3]), 0.4)
    with pytest.raises(ConfigError, match="poses must be"):
        pose_features(model, np.zeros(5), PAIRS)


def test_random_poses_stay_in_their_ranges_and_the_svm_learns_a_valid_region(textured_arm):
    model = textured_arm[0]()
    rng = np.random.default_rng(0)
    ranges = np.array([[-1.5, 1.5], [-1.5, 1.5], [0.0, 2.5]])
    Q = random_poses(model, ranges, 500, rng)
    assert np.all((Q[:, 7:] >= ranges[:, 0]) & (Q[:, 7:] <= ranges[:, 1]))
    assert np.allclose(np.linalg.norm(Q[:, 3:7], axis=1), 1.0)
    # "valid": upright, elbow bent 0.5-1.5 rad, shoulder within 0.4 rad
    valid = np.zeros((400, 10))
    valid[:, 2], valid[:, 3] = 1.0, 1.0
    valid[:, 7:9] = rng.uniform(-0.4, 0.4, (400, 2))
    valid[:, 9] = rng.uniform(0.5, 1.5, 400)
    fv, fn = pose_features(model, valid, PAIRS), pose_features(model, Q, PAIRS)
    svm = ValidPoseSvm(C=100.0, sigma=0.5).fit(fv[:300], fn[:400])
    assert np.mean(svm.decision(fv[300:]) > 0) > 0.9
    assert np.mean(svm.decision(fn[400:]) < 0) > 0.9
    assert 0 < svm.n_support < 700
    # [002 eq. 10] from the support vectors equals scikit-learn's own decision function
    X = np.vstack([fv[300:], fn[400:]])
    assert np.allclose(svm.decision(X), svm._svm.decision_function(X), atol=1e-9)
    # its gradient (what T2's gradient projection follows) against central differences
    f, grad = svm.decision_gradient(X[::40])
    assert np.allclose(f, svm.decision(X[::40]), atol=1e-12)
    h, F = 1e-5, X.shape[1]
    numeric = np.stack(
        [
            (svm.decision(X[::40] + h * e) - svm.decision(X[::40] - h * e)) / (2 * h)
            for e in np.eye(F)
        ],
        axis=1,
    )
    assert np.abs(grad).max() > 0.1  # not a flat region: the check means something
    assert np.allclose(grad, numeric, atol=1e-6 * np.abs(numeric).max())
    with pytest.raises(ConfigError, match="features must be"):
        svm.decision(np.zeros((2, 5)))
    with pytest.raises(ConfigError, match="fit"):
        ValidPoseSvm().decision(fv[:1])


def test_mirrored_pose_gives_each_turn_to_the_mirror_limb_reflected():
    rng = np.random.default_rng(3)
    rest = {
        n: Rotation.random(random_state=rng).as_matrix() for n in ("thorax", "lhumerus", "rhumerus")
    }
    lateral = np.array([1.0, 0.0, 0.0])
    # the left upper arm turned 0.5 rad about the vertical, everything else at rest
    turn = Rotation.from_rotvec([0.1, 0.2, 0.5]).as_matrix()
    pose = {
        "thorax": rest["thorax"],
        "lhumerus": turn @ rest["lhumerus"],
        "rhumerus": rest["rhumerus"],
    }
    out = mirrored_rotations(pose, rest, lateral)
    assert np.allclose(out["thorax"], rest["thorax"])
    assert np.allclose(out["lhumerus"], rest["lhumerus"])  # the left arm now rests
    mirrored_turn = Rotation.from_matrix(out["rhumerus"] @ rest["rhumerus"].T).as_rotvec()
    assert np.allclose(mirrored_turn, [0.1, -0.2, -0.5])  # axial vector: −M ω
    assert np.isclose(np.linalg.det(out["rhumerus"]), 1.0)
    back = mirrored_rotations(out, rest, lateral)  # mirroring twice is the pose again
    assert all(np.allclose(back[n], pose[n]) for n in pose)


def test_negatives_over_a_full_turn_reach_beyond_the_joint_ranges(textured_arm):
    model = textured_arm[0]()
    joint = np.array([[-1.5, 1.5], [-1.5, 1.5], [0.0, 2.5]])
    assert np.array_equal(negative_ranges(joint, "joint-ranges"), joint)
    full = negative_ranges(joint, "full-turn")
    assert np.allclose(full, [[-np.pi, np.pi]] * 3)
    Q = random_poses(model, full, 2000, np.random.default_rng(1))
    elbow = Q[:, 9]
    assert np.mean(elbow < 0.0) > 0.3  # bent backwards: beyond the joint range
    assert elbow.min() < -3.0 and elbow.max() > 3.0
    with pytest.raises(ConfigError, match="hinges must be one of"):
        negative_ranges(joint, "everywhere")
    with pytest.raises(ConfigError, match="joint_ranges must be"):
        negative_ranges(np.zeros(3), "full-turn")
