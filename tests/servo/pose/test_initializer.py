"""Eigenspace initial pose of a detected object [004 §5.2]: offset and roll compensation,
hypotheses verified on the image's edges [004 Fig. 11]."""

from __future__ import annotations

import numpy as np
import pytest

from servo.geometry.se3 import so3_log
from servo.interfaces import CameraFrame, Detection
from servo.pose.eigenspace import EigenspaceConfig, EigenspacePoseModel
from servo.pose.initializer import EigenspaceInitializer, edge_verifier


@pytest.mark.render
def test_offset_and_roll_compensation_follow_the_object(trained):
    """A training pose seen off-centre and rolled: placed as when centred. (Read with the
    nearest training poses: the manifold would read the resampled crop's small changes as
    a turn, up to a quarter of the paper's 45° grid step.)"""
    views, _, shifted = trained
    config = EigenspaceConfig(interpolation="inverse_distance")
    model = EigenspacePoseModel(config).fit(
        views.images, views.T_cam_obj, views.windows, views.camera
    )
    init = EigenspaceInitializer({"rice_package": model})
    errors = []
    for k in (0, 1, 2):  # off-centre, centred, off-centre with the camera rolled by 34°
        frame = CameraFrame("s", shifted.images[k], shifted.camera, shifted.T_world_cam[k], 0.0)
        T = init.initialize(frame, Detection("rice_package", tuple(shifted.windows[k]), 2.0))
        T_true = shifted.T_cam_obj[k]
        errors.append(np.linalg.norm(T[:3, 3] - T_true[:3, 3]))
        rot = np.degrees(np.linalg.norm(so3_log(T_true[:3, :3].T @ T[:3, :3])))
        assert rot < 6.0
    # the object 6-7 cm off the axis, or seen by a rolled camera, is placed as when centred
    assert max(errors) < 0.01
    # without compensation the same view would be off by the aim offset
    no_comp = np.linalg.norm(views.T_cam_obj[27][:3, 3] - shifted.T_cam_obj[0][:3, 3])
    assert no_comp > 0.05


@pytest.mark.render
def test_verified_hypotheses_refine_onto_the_edges(trained):
    _, model, shifted = trained
    plain = EigenspaceInitializer({"rice_package": model})
    verified = EigenspaceInitializer({"rice_package": model}, verifier=edge_verifier())
    for k in range(3):
        frame = CameraFrame("s", shifted.images[k], shifted.camera, shifted.T_world_cam[k], 0.0)
        det = Detection("rice_package", tuple(shifted.windows[k]), 2.0)
        T_true = shifted.T_cam_obj[k]
        e_plain = np.linalg.norm(plain.initialize(frame, det)[:3, 3] - T_true[:3, 3])
        T = verified.initialize(frame, det)
        e_ver = np.linalg.norm(T[:3, 3] - T_true[:3, 3])
        rot = np.degrees(np.linalg.norm(so3_log(T_true[:3, :3].T @ T[:3, :3])))
        assert e_ver < 3e-3 and rot < 1.0
        assert e_ver <= max(e_plain, 1e-3)  # never worse than the unverified pose


def test_levelled_turns_the_object_upright_and_keeps_its_yaw():
    from servo.geometry.se3 import so3_exp
    from servo.pose.initializer import levelled, tilt_deg

    R_base_cam = so3_exp(np.array([-2.0, 0.3, 0.1]))  # a camera looking down at the table
    R_base_obj = so3_exp(np.array([0.0, 0.0, 0.6])) @ so3_exp(np.array([0.35, 0.0, 0.0]))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R_base_cam.T @ R_base_obj, [0.05, -0.02, 0.6]
    assert tilt_deg(T, R_base_cam) == pytest.approx(np.degrees(0.35), abs=1e-6)
    L = levelled(T, R_base_cam)
    assert tilt_deg(L, R_base_cam) < 1e-6 and np.allclose(L[:3, 3], T[:3, 3])
    x_before, x_after = R_base_obj[:, 0], R_base_cam @ L[:3, 0]
    yaw = np.arctan2(x_after[1], x_after[0])
    assert yaw == pytest.approx(np.arctan2(x_before[1], x_before[0]), abs=0.05)  # kept


@pytest.mark.render
def test_the_upright_prior_prefers_a_level_pose_to_a_better_scored_tilted_one(trained):
    from servo.geometry.se3 import so3_exp
    from servo.pose.initializer import tilt_deg

    _, model, shifted = trained
    frame = CameraFrame("s", shifted.images[1], shifted.camera, shifted.T_world_cam[1], 0.0)
    det = Detection("rice_package", tuple(shifted.windows[1]), 2.0)
    R_base_cam = frame.T_base_cam[:3, :3]

    def tilting_verifier(frame, label, T):
        """Refines every candidate but the levelled ones onto a pose tipped 30° over, and
        scores that above them (an edge fit fooled by the print)."""
        if tilt_deg(T, R_base_cam) < 1e-6:  # a levelled candidate
            return T, 0.5
        tipped = T.copy()
        tipped[:3, :3] = R_base_cam.T @ so3_exp(np.array([0.52, 0, 0])) @ R_base_cam @ T[:3, :3]
        return tipped, 0.9

    free = EigenspaceInitializer({"rice_package": model}, verifier=tilting_verifier)
    prior = EigenspaceInitializer(
        {"rice_package": model}, verifier=tilting_verifier, upright_deg=10.0
    )
    assert tilt_deg(free.initialize(frame, det), R_base_cam) > 10.0
    assert tilt_deg(prior.initialize(frame, det), R_base_cam) < 1e-6


def test_searched_poses_turn_about_z_and_scale_the_distance_nearest_first():
    from servo.geometry.se3 import so3_exp
    from servo.pose.initializer import searched_poses

    T = np.eye(4)
    T[:3, :3], T[:3, 3] = so3_exp(np.array([0.3, -0.2, 0.5])), [0.05, -0.03, 0.4]
    poses = searched_poses(T, (-10.0, 20.0), (0.85,))
    assert len(poses) == 5  # 3 turns x 2 distances, less T itself
    turns, scales = [], []
    for P in poses:
        dR = T[:3, :3].T @ P[:3, :3]
        assert np.allclose(dR[:, 2], [0, 0, 1], atol=1e-9)  # a turn about the object's z
        turns.append(np.degrees(np.arctan2(dR[1, 0], dR[0, 0])))
        k = np.linalg.norm(P[:3, 3]) / np.linalg.norm(T[:3, 3])
        assert np.allclose(P[:3, 3], k * T[:3, 3])  # along the line of sight
        scales.append(k)
    np.testing.assert_allclose(turns[:2], [-10.0, 0.0], atol=1e-9)  # the smallest changes
    np.testing.assert_allclose(scales[:2], [1.0, 0.85])
    assert (turns[-1], scales[-1]) == pytest.approx((20.0, 0.85))  # the largest last


@pytest.mark.render
def test_the_search_finds_a_pose_only_a_searched_one_verifies(trained):
    """No hypothesis verifies; a pose 20° round and 15 % nearer than the interpolated one
    does: the search returns it, and without the search the unverified pose comes back."""
    from servo.pose.initializer import searched_poses

    _, model, shifted = trained
    frame = CameraFrame("s", shifted.images[1], shifted.camera, shifted.T_world_cam[1], 0.0)
    det = Detection("rice_package", tuple(shifted.windows[1]), 2.0)
    plain = EigenspaceInitializer({"rice_package": model}).initialize(frame, det)
    wanted = searched_poses(plain, (20.0,), (0.85,))[-1]

    def only_wanted(frame, label, T):
        return (T, 0.7) if np.allclose(T, wanted, atol=1e-9) else None

    search = ((-10.0, 10.0, -20.0, 20.0), (0.85, 1.15))
    found = EigenspaceInitializer({"rice_package": model}, verifier=only_wanted, search=search)
    np.testing.assert_allclose(found.initialize(frame, det), wanted, atol=1e-9)
    unsearched = EigenspaceInitializer({"rice_package": model}, verifier=only_wanted)
    np.testing.assert_allclose(unsearched.initialize(frame, det), plain, atol=1e-9)
