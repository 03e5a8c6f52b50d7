"""HumanPose names its joints, and the package's trackers are HumanTrackers that fill them."""

from __future__ import annotations

import math

import numpy as np
import pytest

import servo.human
from servo.geometry.camera import CameraModel
from servo.human import JOINT_BODIES, HumanPose, HumanTracker, SilhouetteXorTracker, TrackStatus
from servo.human.xor import XorFitConfig
from servo.interfaces import CameraFrame


def test_a_pose_finds_its_joints_by_name():
    positions = np.arange(9.0).reshape(3, 3)
    pose = HumanPose(np.zeros(2), positions, TrackStatus.OK, ["root", "lhumerus", "lradius"])
    assert pose.joint_names == ("root", "lhumerus", "lradius")
    assert np.array_equal(pose.positions_of(["lradius", "root"]), positions[[2, 0]])
    with pytest.raises(KeyError, match="rwrist"):
        pose.positions_of(["rwrist"])
    with pytest.raises(ValueError, match="3 joint positions but 2 joint names"):
        HumanPose(np.zeros(2), positions, TrackStatus.OK, ("root", "lhumerus"))


def test_the_package_exports_the_four_trackers():
    for name in ("HierarchicalSfsTracker", "SilhouetteXorTracker", "ConstrainedBodyTracker",
                 "VolumeApfTracker"):  # fmt: skip
        assert name in servo.human.__all__
        assert hasattr(getattr(servo.human, name), "update")


def test_the_xor_tracker_names_the_studio_joints(humanoid, camera_ring):
    """From its start pose, on the model's own silhouettes, the tracker reports the 15
    joints by body name, where the model puts those bodies."""
    model, q = humanoid
    cam = CameraModel.from_fovy(math.radians(50), 80, 60)
    poses = camera_ring(2, target=(0.0, 0.0, 1.0), height=1.0)
    frames = {
        f"c{k}": CameraFrame(f"c{k}", np.zeros((60, 80, 3), np.uint8), cam, T, 0.0)
        for k, T in enumerate(poses)
    }
    config = XorFitConfig(evaluations_per_dof=2)
    tracker = SilhouetteXorTracker(model, dict.fromkeys(frames), q, config, prediction=0.0)
    assert isinstance(tracker, HumanTracker)
    tracker.prepare(frames)
    pose = tracker.update_silhouettes([model.silhouette(q, cam, T) for T in poses])
    assert pose.joint_names == JOINT_BODIES
    pos, _ = model.forward(q)
    truth = pos[[model.body(n) for n in pose.joint_names]]
    assert np.linalg.norm(pose.positions_of(JOINT_BODIES) - truth, axis=1).max() < 0.03
