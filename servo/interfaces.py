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
from typing import Protocol, runtime_checkable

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
            camera, extrinsic calibration for a fixed camera); for the cameras of a
            room or a capture studio, that watch people, the pose in its own (world)
            frame.
        t: capture time [s].
        occluders: known bodies in front of the scene, in the camera frame
            (servo.geometry.boxes.OrientedBox), e.g. the robot's own gripper
            placed by its kinematics; a model tracker ignores the model
            edges they hide. Empty: nothing known.
        depth: (H, W) depth [m] along the optical axis where the camera is a stereo
            head or a depth camera (inf: no measurement); None for a colour camera.
    """

    name: str
    image: np.ndarray
    camera: CameraModel
    T_base_cam: np.ndarray
    t: float
    occluders: tuple = ()
    depth: np.ndarray | None = None

    def __post_init__(self) -> None:
        img = np.asarray(self.image)
        expected = (self.camera.height, self.camera.width, 3)
        if img.shape != expected or img.dtype != np.uint8:
            raise ConfigError(
                f"CameraFrame '{self.name}': image must be {expected} uint8, "
                f"got {img.shape} {img.dtype}"
            )
        if self.depth is not None and np.shape(self.depth) != expected[:2]:
            raise ConfigError(
                f"CameraFrame '{self.name}': depth must be {expected[:2]} [m], "
                f"got {np.shape(self.depth)}"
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


# --------------------------------------------------------------------------
# Perception results and the Protocols every perception module implements.
# Each has a vision implementation in servo and an oracle in envs.oracles.


class TrackStatus(enum.Enum):
    """State of a tracker after an update (a lost track is a status, not an error)."""

    OK = "ok"
    LOST = "lost"
    REACQUIRED = "reacquired"


@dataclass(frozen=True)
class Detection:
    """An object found in an image.

    Attributes:
        label: prop name.
        window: (u0, v0, width, height) [px], the window of attention.
        confidence: > 1 positive, < 1 uncertain (SVM distance over margin, [004 Fig. 2]).
    """

    label: str
    window: tuple[float, float, float, float]
    confidence: float

    @property
    def centre(self) -> np.ndarray:
        u0, v0, w, h = self.window
        return np.array([u0 + w / 2.0, v0 + h / 2.0])


@dataclass(frozen=True)
class Track2D:
    """2-D tracking result: image position (2,) [px], velocity (2,) [px/frame], window."""

    position: np.ndarray
    velocity: np.ndarray
    window: tuple[float, float, float, float]
    status: TrackStatus


@dataclass(frozen=True)
class ModelTrack:
    """Model-based tracking result: T_cam_obj (4, 4), covariance (6, 6) of (t, theta u)."""

    T_cam_obj: np.ndarray
    covariance: np.ndarray
    status: TrackStatus


@dataclass(frozen=True)
class SlipState:
    """Slip monitor output: whether the object slips, and T_hand_obj's change since grasp."""

    slipping: bool
    dT_hand_obj: np.ndarray  # (4, 4): inv(T_hand_obj at grasp) @ T_hand_obj now


@dataclass(frozen=True)
class HumanPose:
    """Human tracker output: joint angles (J,) [rad] of the tracker's own model, 3-D joint
    positions (K, 3) [m] in the world frame, and the names (K,) of those joints.

    A joint is named by the body of the person's model whose origin it is (humanoid_CMU
    bodies: "lhumerus" the left shoulder, "lradius" the left elbow, ...): the same name is
    the same joint in every tracker, so trackers reporting different joint sets compare on
    the names they share.
    """

    joint_angles: np.ndarray
    joint_positions: np.ndarray
    status: TrackStatus
    joint_names: tuple[str, ...]

    def __post_init__(self) -> None:
        names = tuple(self.joint_names)
        if len(names) != len(self.joint_positions):
            raise ValueError(
                f"HumanPose: {len(self.joint_positions)} joint positions but "
                f"{len(names)} joint names"
            )
        object.__setattr__(self, "joint_names", names)

    def positions_of(self, names) -> np.ndarray:
        """(N, 3) [m] the positions of the joints ``names`` (N,), in that order."""
        missing = [n for n in names if n not in self.joint_names]
        if missing:
            raise KeyError(f"joints {missing} not reported; joints: {', '.join(self.joint_names)}")
        return np.asarray(self.joint_positions)[[self.joint_names.index(n) for n in names]]


@runtime_checkable
class ObjectDetector(Protocol):
    def detect(self, frame: CameraFrame, label: str) -> Detection | None:
        """The best detection of ``label`` in the frame, or None ("not found")."""


@runtime_checkable
class WindowRefiner(Protocol):
    def refine(self, frame: CameraFrame, detection: Detection) -> Detection | None:
        """The detection with its window tightened onto the whole object it lies on (a
        window on part of it, close up), or None when there is nothing to tighten onto."""


@runtime_checkable
class Tracker2D(Protocol):
    def start(self, frame: CameraFrame, detection: Detection) -> Track2D:
        """Initialise on a detection."""

    def update(self, frame: CameraFrame) -> Track2D:
        """Track into a new frame; status LOST when the target is not found."""


@runtime_checkable
class PoseInitializer(Protocol):
    def initialize(self, frame: CameraFrame, detection: Detection) -> np.ndarray | None:
        """T_cam_obj (4, 4) of the detected object, or None when it cannot tell."""


@runtime_checkable
class ModelTracker(Protocol):
    def start(self, frame: CameraFrame, label: str, T_cam_obj: np.ndarray) -> ModelTrack:
        """Initialise from a pose (typically the PoseInitializer's)."""

    def update(self, frame: CameraFrame) -> ModelTrack:
        """Track the object's pose into a new frame."""


@runtime_checkable
class SlipMonitor(Protocol):
    def start(self, T_hand_obj: np.ndarray) -> None:
        """Remember the grasp: T_hand_obj (4, 4) right after closing."""

    def update(self, T_hand_obj: np.ndarray) -> SlipState:
        """Compare the current (estimated) T_hand_obj with the grasp's."""


@runtime_checkable
class HumanTracker(Protocol):
    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Estimate the person's pose from synchronised calibrated views."""
