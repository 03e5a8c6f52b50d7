"""Articulated SFS [000 §3] on a small synthetic body: one limb moves, the rest stays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.hull import VoxelGrid, carve
from servo.human.sfs.articulated_sfs import (
    NEITHER,
    PART_A,
    PART_B,
    ArticulatedConfig,
    articulated_sfs,
    classify,
    spatial_coherency,
    temporal_consistency,
)
from servo.human.sfs.csp import CspConfig, SurfacePoints, colored_surface_points

CAM = CameraModel.from_fovy(math.radians(45), 320, 240)


def _sequence(textured_arm, poses, angles):
    arm, render, _ = textured_arm
    model = arm()
    grid = VoxelGrid.cube((-0.8, -0.8, 0.2), (0.8, 0.8, 1.8), 64)
    config = CspConfig(boundary_step_px=2, near_m=2.0, far_m=4.2, step_m=0.005)
    csps, frames, motions = [], [], []
    for a in angles:
        q = np.array([0.0, 0.0, 1.0, 1, 0, 0, 0, *a])
        images, sils = render(model, q, poses, CAM)
        hull = carve(grid, sils, [CAM] * len(poses), poses)
        csps.append(colored_surface_points(images, sils, [CAM] * len(poses), poses,
                                           hull.points(), config))  # fmt: skip
        frames.append((images, sils))
        pos, rot = model.forward(q)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = rot[1], pos[1]
        motions.append(T)
    truth = [T @ np.linalg.inv(motions[0]) for T in motions]
    return model, csps, frames, truth


def test_the_shoulder_of_a_moving_arm_is_found_and_its_points_segmented(camera_ring, textured_arm):
    poses = camera_ring(8, 3.0, 1.2, (0, 0, 1.0), 0.2)
    # the whole arm swings about the shoulder (two axes), the elbow held
    angles = [(-0.3 + 0.14 * k, 0.15 * math.sin(1.2 * k), 0.6) for k in range(4)]
    model, csps, frames, truth = _sequence(textured_arm, poses, angles)
    result = articulated_sfs(
        csps, frames, [CAM] * 8, poses, ArticulatedConfig(iterations=2, max_align_points=250)
    )
    shoulder = model.forward(np.array([0.0, 0.0, 1.0, 1, 0, 0, 0, *angles[0]]))[0][1]
    assert np.linalg.norm(result.joint - shoulder) < 0.02
    # the torso's CSPs on B, the arm's far end on A; the dominant part barely moves
    pts, lab = csps[0].points, result.labels[0]
    assert np.mean(lab[pts[:, 0] < -0.05] == PART_B) > 0.8
    assert np.mean(lab[pts[:, 0] > 0.35] == PART_A) > 0.6
    assert all(np.linalg.norm(T[:3, 3]) < 0.005 for T in result.motions_b)
    for T, T_true in zip(result.motions_a, truth, strict=True):
        moved = T[:3, :3] @ shoulder + T[:3, 3]
        assert np.linalg.norm(moved - (T_true[:3, :3] @ shoulder + T_true[:3, 3])) < 0.02


def test_eq7_and_the_coherency_rules_on_hand_made_labels():
    e_a = np.array([1.0, 20.0, 10.0, np.nan])
    e_b = np.array([20.0, 1.0, 12.0, 5.0])
    assert classify(e_a, e_b, 5.0).tolist() == [PART_A, PART_B, NEITHER, NEITHER]
    # one view's outline: samples 0..5 (sample 3 has no CSP), labels A A B A A A
    csp = SurfacePoints(
        np.zeros((5, 3)), np.zeros((5, 3)), np.zeros(5), np.zeros(5, int),
        np.ones((5, 2), bool), np.array([0, 1, 2, 4, 5]),
    )  # fmt: skip
    labels = np.array([PART_A, PART_A, PART_B, PART_A, PART_A])
    # sample 1 has a B neighbour, sample 2 two A neighbours: both lose their label;
    # sample 4's left neighbour (3) is missing, so its right one decides
    assert spatial_coherency(labels, csp, 1).tolist() == [PART_A, NEITHER, NEITHER, PART_A, PART_A]
    assert temporal_consistency(np.array([0, 1, 1]), np.array([0, 1, 0])).tolist() == [0, 1, -1]
    with pytest.raises(ConfigError, match="dominant_keep"):
        ArticulatedConfig(dominant_keep=0.0)
    with pytest.raises(ConfigError, match=">= 3 frames"):
        articulated_sfs([csp, csp], [([], []), ([], [])], [CAM], [np.eye(4)])
