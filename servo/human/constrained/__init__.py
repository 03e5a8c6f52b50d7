"""[002] Upper-body tracking on 3-D points: limb ICP, the articulated projection, the
valid-pose prior, the line initialisation and the constrained tracker."""

from servo.human.constrained.constrained_tracker import ConstrainedBodyTracker, ConstrainedConfig
from servo.human.constrained.limb_icp import UpperBody
from servo.human.constrained.line_init import initial_pose
from servo.human.constrained.pose_prior import ValidPoseSvm, pose_features, random_poses

__all__ = [
    "ConstrainedBodyTracker",
    "ConstrainedConfig",
    "UpperBody",
    "ValidPoseSvm",
    "initial_pose",
    "pose_features",
    "random_poses",
]
