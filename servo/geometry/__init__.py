"""Rigid-body geometry (SE(3)) and the pinhole camera model."""

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import (
    adjoint,
    hat,
    invert,
    se3_exp,
    se3_log,
    so3_exp,
    so3_log,
    transform,
    transform_points,
    yaw_quaternion,
    yaw_rotation,
)

__all__ = [
    "CameraModel",
    "adjoint",
    "hat",
    "invert",
    "se3_exp",
    "se3_log",
    "so3_exp",
    "so3_log",
    "transform",
    "transform_points",
    "yaw_quaternion",
    "yaw_rotation",
]
