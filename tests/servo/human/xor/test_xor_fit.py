"""Silhouette XOR fitting on a small synthetic articulated body (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.body import rasterise_views
from servo.human.xor.xor_fit import XorFitter

CAM = CameraModel.from_fovy(math.radians(45), 320, 240)


def _xor_arm(arm_model):
    """A torso with an upper and a lower arm: hinges about y (shoulder) and z (elbow)."""
    return arm_model({"shoulder": (0, 1.0, 0)}, radii=(0.12, 0.05, 0.04), arm_start_m=0.03)


def _fitter(model, poses):
    levels = ((("root",),), (("shoulder",),), (("elbow",),))  # the body's own hierarchy
    return XorFitter(model, [CAM] * len(poses), poses, levels=levels, joint_bodies=("root",))


def _joints(model, q):
    pos, rot = model.forward(q)
    hand = pos[2] + rot[2] @ [0.3, 0, 0]
    return np.vstack([pos, hand])


def test_the_fit_recovers_a_perturbed_pose_from_exact_silhouettes(camera_ring, arm_model):
    model, poses = _xor_arm(arm_model), camera_ring(6, 3.0, 1.6, (0, 0, 1.0), 0.2)
    q_true = np.array([0.05, -0.03, 1.0, 1, 0, 0, 0, -0.6, 0.9])
    ends, radius = model.capsules_world(q_true)
    sils = rasterise_views(ends, radius, [CAM] * 6, poses)
    fitter = _fitter(model, poses)
    # about one frame of motion at 20 fps: 3 cm, 7 and 9 degrees
    q_start = q_true + np.array([0.02, 0.02, -0.01, 0, 0, 0, 0, 0.12, -0.15])
    q, stats = fitter.fit(q_start, sils)
    assert stats["xor"] < 0.3 * stats["xor_start"]
    err = np.linalg.norm(_joints(model, q) - _joints(model, q_true), axis=1)
    start = np.linalg.norm(_joints(model, q_start) - _joints(model, q_true), axis=1)
    # one hierarchical pass: the root, then each joint with the others held
    assert err.max() < 0.03 and err.mean() < 0.4 * start.mean()


def test_the_xor_error_is_zero_at_the_true_pose_and_counts_disagreement(camera_ring, arm_model):
    model, poses = _xor_arm(arm_model), camera_ring(3, 3.0, 1.6, (0, 0, 1.0), 0.2)
    q = np.array([0.0, 0.0, 1.0, 1, 0, 0, 0, 0.3, 0.4])
    ends, radius = model.capsules_world(q)
    sils = rasterise_views(ends, radius, [CAM] * 3, poses)
    fitter = _fitter(model, poses)
    assert fitter.xor_error(q, sils) == 0
    empty = [np.zeros_like(s) for s in sils]
    assert fitter.xor_error(q, empty) == sum(int(s.sum()) for s in sils)
    with pytest.raises(ConfigError, match="3 silhouettes expected"):
        fitter.xor_error(q, sils[:2])
