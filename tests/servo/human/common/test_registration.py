"""Horn's absolute orientation, hinge angles, scene flow and articulation points."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import fit_rigid, so3_exp, so3_log
from servo.human.common.registration import (
    absolute_orientation,
    articulation_point,
    hinge_angle,
    scene_flow,
)


def test_horn_recovers_a_random_rigid_transform_exactly_in_any_point_order(rng):
    for _ in range(20):
        x1 = rng.normal(size=(30, 3))
        R = so3_exp(rng.normal(size=3) * 1.5)
        c = rng.normal(size=3)
        x2 = x1 @ R.T + c
        R_est, c_est = absolute_orientation(x1, x2)
        assert np.allclose(R_est, R, atol=1e-9) and np.allclose(c_est, c, atol=1e-9)
        order = rng.permutation(30)
        R_perm, c_perm = absolute_orientation(x1[order], x2[order])
        assert np.allclose(R_perm, R_est, atol=1e-12) and np.allclose(c_perm, c_est, atol=1e-12)


def test_horn_about_the_origin_and_under_noise(rng):
    x1 = rng.normal(size=(200, 3))
    R = so3_exp(np.array([0.3, -0.5, 0.9]))
    R_est, c = absolute_orientation(x1, x1 @ R.T, about_centroid=False)
    assert np.allclose(R_est, R, atol=1e-9) and np.all(c == 0)
    noisy = x1 @ R.T + rng.normal(0, 0.01, x1.shape)
    R_noisy, _ = absolute_orientation(x1, noisy)
    assert np.linalg.norm(so3_log(R_noisy.T @ R)) < 0.01  # least squares averages noise out
    with pytest.raises(ConfigError, match=">= 3 corresponding points"):
        absolute_orientation(x1[:2], x1[:2])


def test_horn_agrees_with_the_svd_fit_on_noisy_points(rng):
    """Horn's quaternion method [001 eq. 8] and the SVD (Kabsch) fit minimise the same
    sum of squares [001 eq. 6]: on noisy, badly spread points they give one rotation and
    one translation (to rounding), and neither is ever a reflection."""
    for _ in range(20):
        x1 = rng.normal(size=(12, 3)) * [1.0, 0.3, 0.05]  # nearly planar
        R = so3_exp(rng.normal(size=3) * 2.0)
        x2 = x1 @ R.T + rng.normal(size=3) + rng.normal(0, 0.05, x1.shape)
        R_horn, c_horn = absolute_orientation(x1, x2)
        R_svd, c_svd = fit_rigid(x1, x2)
        assert np.allclose(R_horn, R_svd, atol=1e-9) and np.allclose(c_horn, c_svd, atol=1e-9)
        assert np.isclose(np.linalg.det(R_horn), 1.0)


def test_hinge_angle_reads_the_rotation_about_its_axis(rng):
    axis = np.array([1.0, 0.0, 0.0])
    x1 = rng.normal(size=(50, 3))
    for angle in (-2.0, -0.3, 0.0, 0.7, 2.5):
        R = so3_exp(axis * angle)
        # off-axis motion (noise in the other DOF) is projected away
        wobble = so3_exp(np.array([0.0, 0.05, -0.04]))
        assert math.isclose(hinge_angle(x1, x1 @ R.T, axis), angle, abs_tol=1e-9)
        assert abs(hinge_angle(x1, x1 @ (wobble @ R).T, axis) - angle) < 0.06


def test_scene_flow_recovers_a_known_translation_from_synthetic_flows(rng, camera_ring):
    cam = CameraModel.from_fovy(np.radians(45), 320, 240)
    poses = camera_ring(4)
    X = rng.uniform(-0.3, 0.3, (100, 3))
    move = np.array([0.02, -0.015, 0.03])

    def project(P, T):
        Pc = (P - T[:3, 3]) @ T[:3, :3]
        return np.column_stack([cam.fx * Pc[:, 0] / Pc[:, 2] + cam.cx,
                                cam.fy * Pc[:, 1] / Pc[:, 2] + cam.cy])  # fmt: skip

    flows = np.stack([project(X + move, T) - project(X, T) for T in poses])
    d, used = scene_flow(X, flows, [cam] * 4, poses)
    assert np.all(used == 4)
    assert np.allclose(d, move, atol=1e-9)
    # a point seen in one view only has no 3-D flow; seen in two it does
    valid = np.ones((4, 100), dtype=bool)
    valid[1:, 0] = False
    valid[2:, 1] = False
    d, used = scene_flow(X, flows, [cam] * 4, poses, valid)
    assert np.all(np.isnan(d[0])) and used[0] == 1
    assert np.allclose(d[1], move, atol=1e-9)
    # unmeasured flows given as NaN do not spoil the views that measured them
    flows[~valid] = np.nan
    d, used = scene_flow(X, flows, [cam] * 4, poses, valid)
    assert np.allclose(d[1:], move, atol=1e-9) and np.all(np.isnan(d[0]))


def test_the_svd_joint_estimate_recovers_a_known_pivot_from_two_rigid_motions(rng):
    pivot = np.array([0.1, -0.2, 1.3])
    motions = []
    for w in (np.array([0.4, 0.1, 0.0]), np.array([0.0, 0.2, -0.5])):
        R = so3_exp(w)
        motions.append((R, pivot - R @ pivot))  # a rotation about the pivot
    y, rms = articulation_point(motions)
    assert np.allclose(y, pivot, atol=1e-9) and rms < 1e-9
    # both parts moving: the torso turns too, the limb turns about the shared joint
    torso = [(so3_exp(np.array([0, 0, a])), np.array([a, 0.0, 0.0])) for a in (0.2, -0.3)]
    limb = []
    for (Rt, tt), (Rl, tl) in zip(torso, motions, strict=True):
        limb.append((Rt @ Rl, Rt @ tl + tt))
    y, rms = articulation_point(limb, torso)
    assert np.allclose(y, pivot, atol=1e-9)
    with pytest.raises(ConfigError, match="do not fix the joint"):
        articulation_point(motions[:1])
