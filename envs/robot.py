"""The robot: Kinova Jaco arm (dm_control's model and meshes) with the
parallel-jaw gripper and hand camera, on a holonomic mobile base or a fixed
pedestal, as an entity that owns its MJCF subtree (:class:`Robot`); its
Cartesian velocity interface is envs.arm_control.

Arm actuation: velocity servos (kv = 500, the Jaco's torque limits, as
dm_control's JacoArm), gravity-compensated links, rotor armatures of 0.5 and
0.2 kg m^2, and joint velocity limits of 36 deg/s (joints 1-3) and 48 deg/s
(joints 4-6). A joint-space reference
integrated from the commanded velocities holds the arm still under load.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf
from dm_control.entities.manipulators.kinova import assets_path

from envs.arm_control import ARM_MAX_VELOCITY, ArmVelocityController
from envs.assets import model_path
from envs.cameras import camera_id
from servo.errors import ConfigError
from servo.geometry.se3 import transform, yaw_rotation
from servo.interfaces import Command, TwistFrame

ARM_JOINTS = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6")
ARM_MAX_TORQUE = np.array([30.5, 30.5, 30.5, 6.8, 6.8, 6.8])  # [N m]
ARM_VELOCITY_GAIN = 500.0
ARM_ARMATURE = (0.5, 0.2)  # [kg m^2] large (1-3) and small (4-6) joints
GRIPPER_MAX_CLOSURE = 0.12  # [m] finger travel summed over both fingers
GRIPPER_MAX_FORCE = 100.0  # [N]
GRIPPER_DEFAULT_FORCE = 40.0  # [N]

# Joint angles [rad] of named arm postures, found once with envs.arm_control.solve_posture
# as the best-conditioned solution (largest smallest singular value of the
# tool Jacobian) among random restarts with joint_3 in (1.2, 5.1) rad.
# "carry": tool centre point 0.7 m ahead of the base centre at 1.15 m height,
# pointing forward and 15 deg down, elbow well open (no self-contact nearby),
# so the hand camera looks ahead over the table while the base drives.
POSTURES = {
    "carry": np.array([2.9906, 3.6499, 1.3739, 6.088, 5.7475, 3.5375]),
    # "pedestal_ready": pointing 60 deg down over the near half of the table.
    "pedestal_ready": np.array([2.9893, 3.6265, 1.2906, 0.1759, 0.3431, 2.6717]),
}


def build_arm() -> mjcf.RootElement:
    """Jaco arm with the gripper at its wrist, velocity actuators, gravity compensation."""
    arm = mjcf.from_path(os.path.join(assets_path.KINOVA_ROOT, "jaco_arm.xml"))
    arm.model = "arm"
    for body in arm.find_all("body"):
        body.gravcomp = 1.0
    # dm_control's armatures (4 and 2 kg m^2) make the wrist accelerate at only
    # ~3 rad/s^2 within its torque limit; reflected rotor inertias of a geared
    # arm like the Jaco are far smaller.
    arm.default.default["large_joint"].joint.armature = ARM_ARMATURE[0]
    arm.default.default["small_joint"].joint.armature = ARM_ARMATURE[1]
    for name, vmax, tmax in zip(ARM_JOINTS, ARM_MAX_VELOCITY, ARM_MAX_TORQUE, strict=True):
        joint = arm.find("joint", name)
        arm.actuator.add(
            "velocity",
            name=name,
            joint=joint,
            kv=ARM_VELOCITY_GAIN,
            ctrlrange=(-vmax, vmax),
            forcerange=(-tmax, tmax),
        )
    gripper = mjcf.from_path(str(model_path("robots/parallel_gripper.xml")))
    arm.find("site", "wristsite").attach(gripper)
    return arm


def build_mobile_manipulator() -> tuple[mjcf.RootElement, mjcf.RootElement]:
    """Holonomic base (models_mjcf/robots/mobile_base.xml) carrying the arm.

    Returns (base, arm): the base's root model with the arm attached, and the arm's.
    """
    base = mjcf.from_path(str(model_path("robots/mobile_base.xml")))
    base.model = "robot"
    arm = build_arm()
    base.find("site", "arm_mount").attach(arm)
    return base, arm


@dataclass(frozen=True)
class RobotNames:
    """Full MJCF names of the robot's parts in a compiled scene."""

    arm_joints: tuple[str, ...]
    arm_actuators: tuple[str, ...]
    base_joints: tuple[str, ...]  # empty on the pedestal
    base_actuators: tuple[str, ...]
    finger_joints: tuple[str, str]
    gripper_actuator: str
    hand_camera: str
    tcp_site: str
    base_body: str  # body whose frame is the robot's "base" frame
    arm_base_body: str

    @classmethod
    def find(
        cls, arm: mjcf.RootElement, base: mjcf.RootElement | None, base_body: str
    ) -> RobotNames:
        def fid(root, kind, name):
            el = root.find(kind, name)
            if el is None:
                raise KeyError(f"{kind} '{name}' missing from {root.model}")
            return el.full_identifier

        return cls(
            arm_joints=tuple(fid(arm, "joint", n) for n in ARM_JOINTS),
            arm_actuators=tuple(fid(arm, "actuator", n) for n in ARM_JOINTS),
            base_joints=()
            if base is None
            else tuple(fid(base, "joint", n) for n in ("x", "y", "yaw")),
            base_actuators=()
            if base is None
            else tuple(fid(base, "actuator", n) for n in ("vx", "vy", "wz")),
            finger_joints=(
                fid(arm, "joint", "parallel_gripper/finger_left"),
                fid(arm, "joint", "parallel_gripper/finger_right"),
            ),
            gripper_actuator=fid(arm, "actuator", "parallel_gripper/grip"),
            hand_camera=fid(arm, "camera", "parallel_gripper/hand_camera"),
            tcp_site=fid(arm, "site", "parallel_gripper/tcp"),
            base_body=base_body,
            arm_base_body=fid(arm, "body", "b_base"),
        )


def planar_transform(x: float, y: float, yaw: float) -> np.ndarray:
    """Pose (4, 4) at (x, y) [m] on the floor, turned by ``yaw`` [rad] about z."""
    return transform(yaw_rotation(yaw), np.array([x, y, 0.0]))


class Robot:
    """The robot as an entity owning its MJCF subtree, the dm_control way.

    ``Robot(mobile)`` builds the model: the holonomic base carrying the arm
    (``mobile``), or the arm alone for the pedestal. ``attach(arena)`` puts it
    into a scene's arena, after which ``names`` holds its parts' full MJCF
    names. Once the scene is compiled, ``bind(model, data)`` resolves its
    joints, actuators, site, camera and bodies, and the methods read and drive
    them; ``arm`` is then its Cartesian velocity controller.
    """

    def __init__(self, mobile: bool) -> None:
        self.mobile = bool(mobile)
        if self.mobile:
            self.mjcf_model, self.arm_mjcf = build_mobile_manipulator()
        else:
            self.arm_mjcf = build_arm()
            self.mjcf_model = self.arm_mjcf
        self.names: RobotNames | None = None

    def attach(self, arena: mjcf.RootElement) -> None:
        """Attach to the arena: the base to the world, or the arm to the pedestal's
        ``arm_mount`` site; the arm's base never collides with what carries it."""
        arm_base = self.arm_mjcf.find("body", "b_base")
        if self.mobile:
            arena.worldbody.attach(self.mjcf_model)
            base = self.mjcf_model.find("body", "base")
            self.names = RobotNames.find(self.arm_mjcf, self.mjcf_model, base.full_identifier)
            arena.contact.add("exclude", body1=base, body2=arm_base)
        else:
            arena.find("site", "arm_mount").attach(self.arm_mjcf)
            self.names = RobotNames.find(self.arm_mjcf, None, "pedestal")
            arena.contact.add("exclude", body1=arena.find("body", "pedestal"), body2=arm_base)

    # ------------------------------------------------------ bound to a model
    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Resolve the parts in the compiled ``model``; drive them in ``data``."""
        n, m = self.names, model
        self.model, self.data = model, data
        self.arm = ArmVelocityController(m, data, n.arm_joints, n.arm_actuators)
        self.base_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in n.base_joints], int)
        self.base_act = np.array([m.actuator(a).id for a in n.base_actuators], int)
        self.finger_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in n.finger_joints])
        self.grip_act = m.actuator(n.gripper_actuator).id
        self.tcp_site = m.site(n.tcp_site).id
        self.base_body = m.body(n.base_body).id
        self.hand_camera = camera_id(m, n.hand_camera)

    def reset(self, start: tuple[float, float, float]) -> None:
        """The base at ``start`` (x, y, yaw) [m, m, rad] (mobile only), the arm in its
        posture, the gripper open with its default force limit."""
        d = self.data
        if self.mobile:
            d.qpos[self.base_qadr] = start
        d.qpos[self.arm.qpos_adr] = POSTURES["carry" if self.mobile else "pedestal_ready"]
        d.ctrl[self.grip_act] = 0.0
        self.model.actuator_forcerange[self.grip_act] = (
            -GRIPPER_DEFAULT_FORCE,
            GRIPPER_DEFAULT_FORCE,
        )

    def apply(self, command: Command) -> None:
        """Set base and gripper controls from a Command (the arm is servoed per substep)."""
        if not isinstance(command, Command):
            raise ConfigError(f"step() needs a servo.interfaces.Command, got {type(command)}")
        m, d = self.model, self.data
        if self.mobile:
            vx, vy, wz = command.base_twist
            R = yaw_rotation(d.qpos[self.base_qadr[2]])  # base -> world, element-wise below
            d.ctrl[self.base_act] = (R[0, 0] * vx + R[0, 1] * vy, R[1, 0] * vx + R[1, 1] * vy, wz)
        elif np.any(command.base_twist):
            raise ConfigError("Command.base_twist must be zero on the pedestal scene")
        if command.gripper_closure is not None:
            d.ctrl[self.grip_act] = command.gripper_closure * GRIPPER_MAX_CLOSURE
        if command.grip_force is not None:
            f = min(command.grip_force, GRIPPER_MAX_FORCE)
            m.actuator_forcerange[self.grip_act] = (-f, f)

    def arm_joint_velocities(self, command: Command, dt: float) -> np.ndarray:
        """Joint velocities (6,) [rad/s] realising the command's arm twist over dt [s]."""
        frame = (
            ("camera", self.hand_camera)
            if command.arm_frame is TwistFrame.CAMERA
            else ("site", self.tcp_site)
        )
        return self.arm.joint_velocities(command.arm_twist, frame, dt)

    @property
    def gripper_opening(self) -> float:
        """Distance between the fingers [m]."""
        return float(GRIPPER_MAX_CLOSURE - self.data.qpos[self.finger_qadr].sum())

    @property
    def gripper_force(self) -> float:
        """The gripper actuator's force now [N]."""
        return float(self.data.actuator_force[self.grip_act])

    def T_world_base(self) -> np.ndarray:
        """Pose (4, 4) of the robot's base frame in the world."""
        b = self.base_body
        return transform(self.data.xmat[b].reshape(3, 3), self.data.xpos[b])

    def T_world_tcp(self) -> np.ndarray:
        """Pose (4, 4) of the tool centre point in the world."""
        s = self.tcp_site
        return transform(self.data.site_xmat[s].reshape(3, 3), self.data.site_xpos[s])
