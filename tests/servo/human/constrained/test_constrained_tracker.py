"""Constraint-based upper-body tracking [002 §4–7] and depth points."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.depth import DepthBackground, depth_points
from servo.human.constrained.articulated_projection import joint_constraint_matrix, nullspace_basis
from servo.human.constrained.constrained_tracker import ConstrainedBodyTracker, ConstrainedConfig
from servo.human.constrained.limb_icp import LANDMARKS, UNSEEN_VARIANCE, UpperBody, apply_motions
from servo.human.constrained.pose_prior import ValidPoseSvm, pose_features, random_poses
from servo.interfaces import TrackStatus


@pytest.fixture
def observe(humanoid, capsule_surface_points):
    """observe(q, rng) -> exact points on the upper body's surface at pose q."""

    def points(q, rng, per_capsule=150):
        body, R, p = UpperBody.of_body(humanoid[0], q)
        return capsule_surface_points(
            body.capsules_world(R, p), body.capsule_radius, per_capsule, rng
        )

    return points


def _bent(model, q, elbow_rad, shoulder_rad=0.0):
    qk = q.copy()
    qk[model.joint_qadr[model.joint("lradiusrx")]] += elbow_rad
    qk[model.joint_qadr[model.joint("lhumerusrz")]] += shoulder_rad
    return qk


def _truth(model, q):
    body, R, p = UpperBody.of_body(model, q)
    return body.landmarks(R, p)


def test_t1_follows_moving_limbs_and_keeps_the_joints(humanoid, observe):
    model, q = humanoid
    rng = np.random.default_rng(1)
    tracker = ConstrainedBodyTracker(model, q)
    for k in range(1, 7):
        qk = _bent(model, q, 0.12 * k, 0.06 * k)
        qk[:3] += [0.01 * k, 0.0, 0.0]  # the whole body drifts too
        pose = tracker.update_points(observe(qk, rng))
        err = np.linalg.norm(pose.joint_positions - _truth(model, qk), axis=1)
        assert pose.status is TrackStatus.OK and pose.joint_names == LANDMARKS
        assert err.max() < 0.002, (k, err)  # exact points: ICP converges
    J = tracker.body.joints_world(tracker.R, tracker.p)
    assert np.allclose(J[:, 0], J[:, 1], atol=1e-9)  # articulated throughout


@pytest.fixture(scope="module")
def elbow_svm(humanoid):
    """Valid: the rest pose with the left elbow bent 0-1 rad (other joints jittered)."""
    model, q = humanoid
    rng = np.random.default_rng(4)
    valid = []
    for e in rng.uniform(0.0, 1.0, 400):
        qk = _bent(model, q, e)
        qk[7:] += rng.normal(scale=0.03, size=len(qk) - 7)
        valid.append(qk)
    ranges = np.tile([-np.pi, np.pi], (len(model.joint_names), 1))
    invalid = random_poses(model, ranges, 1500, rng)
    bent = [_bent(model, q, e) for e in np.linspace(1.6, 2.6, 100)]
    X_valid = pose_features(model, np.array(valid))
    X_invalid = np.vstack([pose_features(model, invalid), pose_features(model, np.array(bent))])
    return ValidPoseSvm(C=100.0, sigma=1.0).fit(X_valid, X_invalid)


def test_t2_keeps_the_pose_valid_where_t1_follows_the_data(humanoid, elbow_svm, observe):
    model, q = humanoid
    rng = np.random.default_rng(2)
    t1 = ConstrainedBodyTracker(model, q)
    # exact points make any departure from them dear: no gate, the constraint alone
    t2 = ConstrainedBodyTracker(model, q, svm=elbow_svm, config=ConstrainedConfig(svm_gate=np.inf))
    for k in range(1, 12):  # the elbow bends to 2.2 rad, beyond the learnt 0-1 rad
        Y = observe(_bent(model, q, 0.2 * k), rng)
        t1.update_points(Y)
        t2.update_points(Y)
    f1, f2 = (float(elbow_svm.decision(t.features(t.R))[0]) for t in (t1, t2))
    assert f1 < 0.0  # T1 went where the points are, an invalid pose
    # T2 held near the valid boundary (the bounded steps do not enforce f >= 0 strictly)
    assert f2 > -1.0 and f2 > f1 + 1.5
    assert t2.last_stats["svm_steps"] > 0
    # the gate: a valid pose dearer than svm_gate in [002 eq. 11]'s criterion is refused (the
    # library does not cover what the points show) and T2 follows the data as T1 does
    t2_gated = ConstrainedBodyTracker(
        model, q, svm=elbow_svm, config=ConstrainedConfig(svm_gate=0.0)
    )
    for k in range(1, 12):
        t2_gated.update_points(observe(_bent(model, q, 0.2 * k), rng))
    assert t2_gated.last_stats["svm_rejected"] > 0
    assert abs(float(elbow_svm.decision(t2_gated.features(t2_gated.R))[0]) - f1) < 0.5


def test_the_svm_step_moves_what_the_points_leave_free(humanoid, elbow_svm):
    """Eq. 11's metric: a limb without points (here the left forearm) takes the whole
    correction back to a valid pose; the measured limbs stay."""
    model, q = humanoid
    tracker = ConstrainedBodyTracker(model, _bent(model, q, 2.2), svm=elbow_svm)
    R, p, body = tracker.R, tracker.p, tracker.body
    joints = body.joints_world(R, p)[:, 0]
    V = nullspace_basis(joint_constraint_matrix(joints, body.joint_pairs, len(R)))
    free = body.limb_names.index("lforearm")
    Sigma = 1e-6 * np.eye(6 * len(R))
    Sigma[6 * free : 6 * free + 6, 6 * free : 6 * free + 6] = UNSEEN_VARIANCE * np.eye(6)
    f_before = tracker.decision(R)
    delta, steps, cost = tracker._valid(R, p, V, Sigma, np.zeros(V.shape[1]))
    motion = (V @ delta).reshape(-1, 6)
    R_after, _ = apply_motions(R, p, V @ delta)
    assert f_before < 0.0 and steps > 0
    assert tracker.decision(R_after) > f_before + 1.0
    turn = np.linalg.norm(motion[:, :3], axis=1)
    assert turn[free] > 0.3  # the forearm turned back towards the learnt 0-1 rad
    assert np.delete(turn, free).max() < 1e-3 * turn[free]
    # [002 eq. 11]'s criterion at δ*: the free limb's motion costs next to nothing
    assert np.isclose(
        cost, float(motion.reshape(-1) @ np.linalg.solve(Sigma, V @ delta)), rtol=1e-6
    )
    assert cost < 0.05


def test_depth_foreground_and_points():
    cam = CameraModel(np.array([[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]]), 64, 48)
    rng = np.random.default_rng(0)
    wall = 5.0 + rng.normal(scale=0.02, size=(6, 48, 64))
    bg = DepthBackground(wall)
    z = 5.0 + rng.normal(scale=0.02, size=(48, 64))
    z[10:20, 30:40] = 2.0  # something in front
    z[0, 0] = np.inf  # no measurement
    fg = bg.foreground(z)
    assert fg[10:20, 30:40].all() and fg.sum() == 100
    T = np.eye(4)
    T[:3, 3] = [1.0, 2.0, 3.0]
    P = depth_points(z, fg, cam, T)
    assert np.allclose(P[:, 2], 5.0)  # 2 m along the optical axis + the camera's height
    v, u = 10, 30
    assert np.allclose(P[0], [1 + (u - 32) / 100 * 2, 2 + (v - 24) / 100 * 2, 5.0])
    with pytest.raises(ConfigError, match="like the background"):
        bg.foreground(np.zeros((10, 10)))


def test_bad_points_are_refused(humanoid):
    model, q = humanoid
    tracker = ConstrainedBodyTracker(model, q)
    with pytest.raises(ConfigError, match="finite"):
        tracker.update_points(np.full((10, 3), np.nan))
    from servo.interfaces import CameraFrame

    cam = CameraModel(np.array([[100.0, 0, 32], [0, 100.0, 24], [0, 0, 1]]), 64, 48)
    colour = CameraFrame("c", np.zeros((48, 64, 3), np.uint8), cam, np.eye(4), 0.0)
    with pytest.raises(ConfigError, match="needs frames with depth"):
        tracker.update({"c": colour})
    stereo = CameraFrame("c", colour.image, cam, np.eye(4), 0.0, depth=np.ones((48, 64)))
    with pytest.raises(ConfigError, match="no depth background"):
        tracker.update({"c": stereo})
    with pytest.raises(ConfigError, match="depth must be"):
        CameraFrame("c", colour.image, cam, np.eye(4), 0.0, depth=np.ones((4, 4)))


def test_three_lines_initialise_the_canonical_pose(humanoid, capsule_surface_points):
    from servo.human.constrained.line_init import initial_pose

    model, q = humanoid  # the rest pose: upright, arms stretched
    body, R0, p0 = UpperBody.of_body(model, q)
    rng = np.random.default_rng(6)
    for heading in (0.4, 2.5, -1.8):
        qk = q.copy()
        qk[:3] += [0.4, -0.3, 0.02]
        qk = _bent(model, qk, 0.0, 0.25)  # the left arm raised 14 deg
        c, s = np.cos(heading / 2), np.sin(heading / 2)
        w, x, y, z = qk[3:7]  # turn about the vertical: q_turn * q
        qk[3:7] = [c * w - s * z, c * x - s * y, c * y + s * x, c * z + s * w]
        bk, Rk, pk = UpperBody.of_body(model, qk)
        Y = capsule_surface_points(bk.capsules_world(Rk, pk), bk.capsule_radius, 150, rng)
        Y += rng.normal(scale=0.01, size=Y.shape)  # stereo noise
        Rk_forward = Rk[0] @ R0[0].T @ np.array([0.0, -1.0, 0.0])  # the rest pose faces -y
        R, p = initial_pose(body, R0, p0, Y, toward_camera=Rk_forward)
        err = np.linalg.norm(body.landmarks(R, p) - bk.landmarks(Rk, pk), axis=1)
        assert err.max() < 0.08, (heading, err)  # 2-6 cm; a flipped heading: > 0.3 m


def test_a_constant_motion_is_predicted(humanoid, observe):
    from servo.human.constrained.constrained_tracker import ConstrainedConfig

    model, q = humanoid
    rng = np.random.default_rng(3)
    tracker = ConstrainedBodyTracker(model, q, config=ConstrainedConfig(prediction=1.0))
    for k in range(1, 4):  # the body drifts 1 cm and the elbow bends 0.1 rad a frame
        qk = _bent(model, q, 0.1 * k)
        qk[:3] += [0.01 * k, 0.0, 0.0]
        tracker.update_points(observe(qk, rng))
    R, p = tracker._predicted()
    q4 = _bent(model, q, 0.4)
    q4[:3] += [0.04, 0.0, 0.0]
    assert np.max(np.linalg.norm(tracker.body.landmarks(R, p) - _truth(model, q4), axis=1)) < 0.005
