"""Hierarchical tracking with the 9-part model [000 §4.2] on ray-cast textured views."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.hull import VoxelGrid, carve
from servo.human.sfs.articulated_model import JOINT_BODY, JOINTS, N_DOF, model_from_body
from servo.human.sfs.csp import CspConfig, colored_surface_points
from servo.human.sfs.hierarchical_tracker import (
    HierarchicalConfig,
    HierarchicalSfsTracker,
    whole_views,
)
from servo.interfaces import TrackStatus

CAM = CameraModel.from_fovy(math.radians(50), 320, 240)


def _texture(body: np.ndarray, local: np.ndarray) -> np.ndarray:
    """A pattern fixed to each body, 15-30 cm periods (a person's clothes seen at 3 m; the
    arm fixture's pattern aliases on the humanoid's limbs): (N, 3) RGB from body points."""
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    phase = 0.7 * body
    return np.column_stack([128 + 90 * np.sin(30 * x + 20 * z + phase),
                            128 + 90 * np.cos(25 * y + 30 * z + 2 * phase),
                            128 + 90 * np.sin(20 * (x + y) + 3 * phase)])  # fmt: skip


def _turned(q0, model, yaw, shift, hinges):
    """q0 with the root turned by yaw about z and shifted (3,), and hinges changed."""
    q = q0.copy()
    q[:3] += shift
    c, s = math.cos(yaw / 2), math.sin(yaw / 2)
    w0, v0 = q0[3], q0[4:7]
    # root quaternion: the yaw applied in the world, before the rest pose's rotation
    q[3] = c * w0 - s * v0[2]
    q[4:7] = c * v0 + w0 * np.array([0, 0, s]) + s * np.cross([0, 0, 1.0], v0)
    for name, delta in hinges.items():
        q[model.joint_qadr[model.joint(name)]] += delta
    return q


@pytest.fixture(scope="module")
def scene(humanoid, camera_ring, textured_arm):
    model, q0 = humanoid
    _, arm_images, _ = textured_arm

    def images_of(model, q, poses, cam):
        return arm_images(model, q, poses, cam, texture=_texture)

    poses = camera_ring(8, 3.0, 1.7, (0.0, 0.0, 1.0), 0.1)
    cams = [CAM] * len(poses)
    images, sils = images_of(model, q0, poses, CAM)
    grid = VoxelGrid.cube((-1.1, -1.1, 0.0), (1.1, 1.1, 2.2), 128)
    hull = carve(grid, sils, cams, poses)
    config = CspConfig(boundary_step_px=2, near_m=1.5, far_m=4.6, visibility_tolerance_m=0.015)
    csp = colored_surface_points(images, sils, cams, poses, hull.points(), config)
    return model, q0, poses, cams, images_of, model_from_body(csp, model, q0)


def _truth(model, q):
    pos, _ = model.forward(q)
    return np.array([pos[model.body(JOINT_BODY[j])] for j in JOINTS])


def test_the_two_step_fit_recovers_the_torso_and_every_limb(scene):
    model, q0, poses, cams, images_of, art = scene
    q1 = _turned(q0, model, math.radians(8), np.array([0.04, -0.03, 0.0]),
                 {"lhumerusrz": 0.25, "lradiusrx": 0.4, "rhumerusrx": -0.2,
                  "rfemurrx": -0.3, "rtibiarx": 0.4, "lfemurrz": 0.15})  # fmt: skip
    images, sils = images_of(model, q1, poses, CAM)
    tracker = HierarchicalSfsTracker(art, config=HierarchicalConfig(prediction=0.0))
    pose = tracker.update_silhouettes(images, sils, cams, poses)
    assert pose.joint_names == tuple(JOINT_BODY[j] for j in JOINTS)
    truth = _truth(model, q1)
    before = np.linalg.norm(art.joints - truth, axis=1)
    after = np.linalg.norm(pose.joint_positions - truth, axis=1)
    assert np.all(before[[1, 7]] > 0.05)  # the bent elbow and knee moved far
    assert np.all(after < 0.025), dict(zip(JOINTS, np.round(1000 * after), strict=True))
    assert np.mean(after) < 0.01
    assert pose.status is TrackStatus.OK
    assert pose.joint_angles.shape == (N_DOF,)
    # the torso's turn about the vertical is the yaw
    assert abs(pose.joint_angles[5] - math.radians(8)) < math.radians(1.5)


def test_a_bending_arm_and_knee_are_followed_frame_by_frame(scene):
    """Four frames: the elbow bends to 0.8 rad, the knee to 0.6, the body turns 7 degrees;
    each frame fitted from the damped constant-velocity prediction of the last."""
    model, q0, poses, cams, images_of, art = scene
    tracker = HierarchicalSfsTracker(art)
    for k in range(1, 5):
        bends = {"lradiusrx": 0.2 * k, "rhumerusrz": -0.08 * k, "rtibiarx": 0.15 * k}
        q = _turned(q0, model, 0.03 * k, np.array([0.01 * k, 0.0, 0.0]), bends)
        images, sils = images_of(model, q, poses, CAM)
        pose = tracker.update_silhouettes(images, sils, cams, poses)
        error = np.linalg.norm(pose.joint_positions - _truth(model, q), axis=1)
        # (the right arm's 3-DOF shoulder, 85 CSPs on the upper arm, is the weak one: its
        # elbow ends 2-3 cm off in the last frame, the others within 1 cm)
        assert np.all(error < 0.035), (k, dict(zip(JOINTS, np.round(1000 * error), strict=True)))
        assert np.mean(error) < 0.012
    moved = np.linalg.norm(art.joints - _truth(model, q), axis=1)
    assert moved[JOINTS.index("relbow")] > 0.08 and moved[JOINTS.index("rknee")] > 0.03
    # the hinges' angles themselves, not only the joints' positions
    assert abs(pose.joint_angles[18] - 0.8) < 0.1  # left elbow
    assert abs(pose.joint_angles[21] - 0.6) < 0.1  # right knee
    assert abs(pose.joint_angles[5] - 0.12) < 0.03  # the torso's turn about the vertical


def test_a_person_who_is_not_where_the_model_is_is_lost(scene):
    model, q0, poses, cams, images_of, art = scene
    q1 = _turned(q0, model, 0.0, np.array([0.9, 0.0, 0.0]), {})  # a step far beyond reach
    images, sils = images_of(model, q1, poses, CAM)
    config = HierarchicalConfig(prediction=0.0, max_evaluations=5)
    pose = HierarchicalSfsTracker(art, config=config).update_silhouettes(images, sils, cams, poses)
    assert pose.status is TrackStatus.LOST


def test_bad_inputs_are_refused(scene):
    model, q0, poses, cams, images_of, art = scene
    with pytest.raises(ConfigError, match="x_start"):
        HierarchicalSfsTracker(art, x_start=np.zeros(5))
    with pytest.raises(ConfigError, match="prediction"):
        HierarchicalConfig(prediction=1.5)
    tracker = HierarchicalSfsTracker(art)
    with pytest.raises(ConfigError, match="background"):
        from servo.interfaces import CameraFrame

        tracker.update({"cam0": CameraFrame("cam0", np.zeros((240, 320, 3), np.uint8), CAM,
                                            poses[0], 0.0)})  # fmt: skip
    with pytest.raises(ConfigError, match="views"):
        tracker.update_silhouettes([np.zeros((240, 320, 3), np.uint8)], [], cams[:1], poses[:1])


def test_views_that_cut_the_person_off_are_told_apart():
    sils = [np.zeros((240, 320), bool) for _ in range(4)]
    sils[0][50:200, 100:150] = True  # whole
    sils[1][100:240, 100:150] = True  # feet below the image
    sils[2][50:200, 0:40] = True  # cut at the left
    sils[3][50:200, 290:320] = True  # cut at the right
    np.testing.assert_array_equal(whole_views(sils), [True, False, False, False])
