"""[001] Silhouette XOR fitting refined by the corrective motion field, and its tracker."""

from servo.human.xor.motion_field import CorrectiveMotionField, MotionFieldConfig
from servo.human.xor.tracker import SilhouetteXorTracker
from servo.human.xor.xor_fit import XorFitConfig, XorFitter, mean_joint_error_m

__all__ = [
    "CorrectiveMotionField",
    "MotionFieldConfig",
    "SilhouetteXorTracker",
    "XorFitConfig",
    "XorFitter",
    "mean_joint_error_m",
]
