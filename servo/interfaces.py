"""Data types exchanged between the simulation (``envs``) and perception/control.

Everything here is what a real robot would give or take: rendered pixels with
calibration, joint states, odometry; Cartesian velocity commands. Frames:
``world`` (fixed, used by ``envs`` only), ``odom`` (the base's odometry origin),
``base`` (robot base, x forward, z up), ``ee`` (end effector: the gripper's tool
centre point, z = approach, x = closing direction), ``cam`` (OpenCV camera).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel


def _as_finite(name: str, value, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape:
        raise ConfigError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite, got {arr}")
    return arr


@dataclass(frozen=True)
class CameraFrame:
    """One rendered image with its calibration.

    Attributes:
        name: camera name (``hand``, ``standalone``, ``external``).
        image: (H, W, 3) uint8 RGB.
        camera: intrinsics and image size.
        T_base_cam: (4, 4) camera pose in the robot base frame, as the robot
            knows it (forward kinematics and hand-eye calibration for the hand
            camera, extrinsic calibration for a fixed camera).
        t: capture time [s].
    """

    name: str
    image: np.ndarray
    camera: CameraModel
    T_base_cam: np.ndarray
    t: float

    def __post_init__(self) -> None:
        img = np.asarray(self.image)
        expected = (self.camera.height, self.camera.width, 3)
        if img.shape != expected or img.dtype != np.uint8:
            raise ConfigError(
                f"CameraFrame '{self.name}': image must be {expected} uint8, "
                f"got {img.shape} {img.dtype}"
            )


@dataclass(frozen=True)
class Observation:
    """What the robot senses at one control step.

    Attributes:
        t: simulation time [s].
        frames: camera name -> CameraFrame (only the cameras asked for).
        arm_q: (6,) arm joint angles [rad]; arm_qd: (6,) [rad/s].
        gripper_opening: distance between the finger pads [m].
        gripper_force: force the gripper actuator exerts [N] (>= 0 closing).
        T_odom_base: (4, 4) base pose from wheel odometry (planar).
        T_base_ee: (4, 4) end-effector pose from forward kinematics.
    """

    t: float
    frames: dict[str, CameraFrame]
    arm_q: np.ndarray
    arm_qd: np.ndarray
    gripper_opening: float
    gripper_force: float
    T_odom_base: np.ndarray
    T_base_ee: np.ndarray


class TwistFrame(enum.Enum):
    """Frame an arm twist is expressed in (and whose origin it moves)."""

    CAMERA = "camera"  # the hand camera's optical frame
    EE = "ee"  # the gripper's tool centre point


@dataclass(frozen=True)
class Command:
    """One control-period command.

    Attributes:
        base_twist: (3,) (vx [m/s], vy [m/s], wz [rad/s]) in the base frame.
        arm_twist: (6,) (v [m/s], w [rad/s]) of ``arm_frame`` relative to the
            base, expressed in ``arm_frame``.
        arm_frame: TwistFrame of arm_twist.
        gripper_closure: None keeps the current target; 0 = fully open,
            1 = fully closed (the fingers stop on whatever they grasp).
        grip_force: None keeps the current bound; else the maximum gripping
            force [N], > 0.
    """

    base_twist: np.ndarray = field(default_factory=lambda: np.zeros(3))
    arm_twist: np.ndarray = field(default_factory=lambda: np.zeros(6))
    arm_frame: TwistFrame = TwistFrame.CAMERA
    gripper_closure: float | None = None
    grip_force: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "base_twist", _as_finite("Command.base_twist", self.base_twist, (3,))
        )
        object.__setattr__(self, "arm_twist", _as_finite("Command.arm_twist", self.arm_twist, (6,)))
        if not isinstance(self.arm_frame, TwistFrame):
            object.__setattr__(self, "arm_frame", TwistFrame(self.arm_frame))
        if self.gripper_closure is not None and not 0.0 <= self.gripper_closure <= 1.0:
            raise ConfigError(
                f"Command.gripper_closure must be in [0, 1] or None, got {self.gripper_closure}"
            )
        if self.grip_force is not None and not (
            np.isfinite(self.grip_force) and self.grip_force > 0
        ):
            raise ConfigError(f"Command.grip_force must be > 0 [N], got {self.grip_force}")
