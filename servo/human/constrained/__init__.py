"""[002] Upper-body tracking on 3-D points: limb ICP, the articulated projection, the
valid-pose prior, the line initialisation, the constrained tracker, and that tracker in a
room (found, started and kept from RGB-D cameras' depth)."""

from servo.human.constrained.constrained_tracker import ConstrainedBodyTracker, ConstrainedConfig
from servo.human.constrained.limb_icp import UpperBody
from servo.human.constrained.line_init import initial_pose
from servo.human.constrained.pose_prior import ValidPoseSvm, pose_features, random_poses
from servo.human.constrained.room_tracker import RoomBodyTracker, RoomTrackerConfig

__all__ = [
    "ConstrainedBodyTracker",
    "ConstrainedConfig",
    "RoomBodyTracker",
    "RoomTrackerConfig",
    "UpperBody",
    "ValidPoseSvm",
    "initial_pose",
    "pose_features",
    "random_poses",
]
