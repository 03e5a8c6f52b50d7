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
