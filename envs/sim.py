"""Run a scene: seeded reset, 40 ms control steps, observations, ground truth.

:class:`Simulation` is the robot interface ``servo`` talks to (through
:class:`servo.interfaces.Observation` and :class:`servo.interfaces.Command`)
plus the ground truth that only oracles and evaluation may read.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from envs import rendering
from envs.cameras import camera_id, camera_model, camera_pose_world, mujoco_from_opencv_rotation
from envs.config import (
    TABLE_HALF_X_M,
    TABLE_HALF_Y_M,
    SceneConfig,
    footprint_radius,
    footprints_clear,
)
from envs.robot import (
    GRIPPER_DEFAULT_FORCE,
    GRIPPER_MAX_CLOSURE,
    GRIPPER_MAX_FORCE,
    POSTURES,
    ArmVelocityController,
)
from envs.scene import Scene, build_scene
from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, transform
from servo.interfaces import CameraFrame, Command, Observation, TwistFrame

SETTLE_TIME_S = 0.2  # physics run after placing the props, before t = 0


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def planar_transform(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return transform(np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), np.array([x, y, 0.0]))


@dataclass(frozen=True)
class Contact:
    """One active contact (ground truth): geom names, world position [m], normal force [N]."""

    geom1: str
    geom2: str
    pos: np.ndarray
    normal_force: float


class Simulation:
    """A seeded scene the robot acts in.

    Args:
        config: the scene; SceneConfig() is the living room.
        observe_cameras: cameras rendered into each Observation; default the
            hand camera (living room) or the stand-alone camera (pedestal).
    """

    def __init__(
        self, config: SceneConfig | None = None, observe_cameras: tuple[str, ...] | None = None
    ) -> None:
        self.config = config or SceneConfig()
        self.scene: Scene = build_scene(self.config)
        self.physics = self.scene.physics
        self.model: mujoco.MjModel = self.physics.model.ptr
        self.data: mujoco.MjData = self.physics.data.ptr
        m = self.model
        if observe_cameras is None:
            observe_cameras = ("hand",) if self.scene.mobile else ("standalone",)
        for name in observe_cameras:
            self._check_camera(name)
        self.observe_cameras = tuple(observe_cameras)
        self.camera_ids = {k: camera_id(m, v) for k, v in self.scene.cameras.items()}
        r = self.scene.robot
        self.arm = ArmVelocityController(m, self.data, r.arm_joints, r.arm_actuators)
        self._base_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in r.base_joints], int)
        self._base_dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in r.base_joints], int)
        self._base_act = np.array([m.actuator(a).id for a in r.base_actuators], int)
        self._finger_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in r.finger_joints])
        self._grip_act = m.actuator(r.gripper_actuator).id
        self._tcp_site = m.site(r.tcp_site).id
        self._base_body = m.body(r.base_body).id
        self._prop_body = {n: m.body(h.body).id for n, h in self.scene.props.items()}
        self._prop_qadr = {n: m.jnt_qposadr[m.body_jntadr[b]] for n, b in self._prop_body.items()}
        self._prop_geoms = {
            n: (m.geom(h.visual_geom).id, m.geom(h.collision_geom).id)
            for n, h in self.scene.props.items()
        }
        self._prop_tex = {n: m.texture(h.texture).id for n, h in self.scene.props.items()}
        self._tex_original = {n: self._texture_view(t).copy() for n, t in self._prop_tex.items()}
        self._light_diffuse = m.light_diffuse.copy()
        self._body_mass, self._body_inertia = m.body_mass.copy(), m.body_inertia.copy()
        self._table_top_z = float(self.physics.named.data.site_xpos["table_top"][2])
        self._table_xy = self.physics.named.data.site_xpos["table_top"][:2].copy()
        self._renderers = rendering.RendererPool(m)
        self._scratch = mujoco.MjData(m)
        self._noise_rng = np.random.default_rng(0)
        self._T_world_odom = np.eye(4)
        # A scripted disturbance run before every physics step (e.g. a person
        # pulling a prop with apply_prop_force); None: nothing. reset clears it.
        self.substep_hook: Callable[[Simulation], None] | None = None
        self.reset(0)

    # ------------------------------------------------------------------ setup
    def _check_camera(self, name: str) -> None:
        if name not in self.scene.cameras:
            raise ConfigError(f"unknown camera '{name}'; cameras: {', '.join(self.scene.cameras)}")

    def _texture_view(self, tex_id: int) -> np.ndarray:
        m = self.model
        h, w, c = m.tex_height[tex_id], m.tex_width[tex_id], m.tex_nchannel[tex_id]
        adr = m.tex_adr[tex_id]
        return m.tex_data[adr : adr + h * w * c].reshape(h, w, c)

    def _sample_prop_poses(self, rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:
        """Jittered (x, y, yaw) per prop on the table, resampled until none overlap."""
        rnd = self.config.randomization
        poses: dict[str, tuple[float, float, float]] = {}
        for _attempt in range(200):
            poses.clear()
            for p in self.config.props:
                dx, dy = rng.uniform(-rnd.prop_xy, rnd.prop_xy, 2) if rnd.prop_xy else (0, 0)
                dyaw = rng.uniform(-rnd.prop_yaw, rnd.prop_yaw) if rnd.prop_yaw else 0.0
                poses[p.name] = (p.x + dx, p.y + dy, p.yaw + dyaw)
            if self._placement_valid(poses):
                return poses
        raise ConfigError(
            "could not place the props without overlap: reduce "
            "Randomization.prop_xy or the number of props"
        )

    @staticmethod
    def _placement_valid(poses) -> bool:
        """Every prop on the table top, 1 cm clear of the others."""
        for name, (x, y, _) in poses.items():
            r = footprint_radius(name)
            if abs(x) > TABLE_HALF_X_M - r or abs(y) > TABLE_HALF_Y_M - r:
                return False
        return footprints_clear({n: p[:2] for n, p in poses.items()}, lambda a, b: 0.01)

    def reset(self, seed: int) -> Observation:
        """Restart the scene; everything random is drawn from ``seed``."""
        rng = np.random.default_rng(seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)  # also clears the applied forces
        self.substep_hook = None
        rnd = self.config.randomization
        # Robot.
        if self.scene.mobile:
            d.qpos[self._base_qadr] = self.config.robot_start
            self._T_world_odom = planar_transform(*self.config.robot_start)
        d.qpos[self.arm.qpos_adr] = POSTURES["carry" if self.scene.mobile else "pedestal_ready"]
        d.ctrl[self._grip_act] = 0.0
        m.actuator_forcerange[self._grip_act] = (-GRIPPER_DEFAULT_FORCE, GRIPPER_DEFAULT_FORCE)
        if not np.array_equal(m.body_mass, self._body_mass):  # set_prop_mass undone
            m.body_mass[:], m.body_inertia[:] = self._body_mass, self._body_inertia
            mujoco.mj_setConst(m, self._scratch)
        # Props, upright on the table.
        for name, (x, y, yaw) in self._sample_prop_poses(rng).items():
            self.set_prop_pose(name, (x, y), yaw, lift=3e-4)
        # Lights and textures.
        scale = 1.0 + (rng.uniform(-rnd.light, rnd.light, m.nlight) if rnd.light else 0.0)
        m.light_diffuse[:] = self._light_diffuse * np.asarray(scale).reshape(-1, 1)
        for name, tex_id in self._prop_tex.items():
            shift = rng.uniform(-rnd.texture_hue, rnd.texture_hue) if rnd.texture_hue else 0.0
            self._set_texture_hue(name, tex_id, shift)
        self._noise_rng = np.random.default_rng(rng.integers(2**63))
        mujoco.mj_forward(m, d)
        self.arm.reset()
        # Let the props settle on the table, then start the clock.
        for _ in range(int(round(SETTLE_TIME_S / m.opt.timestep))):
            self.arm.apply(np.zeros(6), m.opt.timestep)
            mujoco.mj_step(m, d)
        d.time = 0.0
        d.qvel[self.arm.dof_adr] = 0.0
        self.arm.reset()
        mujoco.mj_forward(m, d)
        return self.observe()

    def _set_texture_hue(self, name: str, tex_id: int, shift_deg: float) -> None:
        original = self._tex_original[name]
        if shift_deg == 0.0:
            shifted = original[..., :3]
        else:
            hsv = cv2.cvtColor(np.ascontiguousarray(original[..., :3]), cv2.COLOR_RGB2HSV)
            hsv[..., 0] = (hsv[..., 0].astype(int) + int(round(shift_deg / 2))) % 180
            shifted = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
        self.set_prop_texture(name, shifted)

    def set_prop_texture(self, name: str, rgb: np.ndarray) -> None:
        """Replace a prop's texture atlas (H, W, 3) uint8 RGB, same size, on every renderer.

        Lasts until the next reset, which restores (or hue-shifts) the original.
        """
        if name not in self._prop_tex:
            raise ConfigError(
                f"unknown prop '{name}' in this scene; props: {', '.join(self._prop_tex)}"
            )
        tex_id = self._prop_tex[name]
        view = self._texture_view(tex_id)
        rgb = np.asarray(rgb)
        if rgb.shape != view.shape[:2] + (3,):
            raise ConfigError(
                f"texture of '{name}' must have shape {view.shape[:2] + (3,)}, got {rgb.shape}"
            )
        if not np.array_equal(view[..., :3], rgb):
            view[..., :3] = rgb
            self._renderers.upload_texture(tex_id)

    # ------------------------------------------------------------------- step
    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, command: Command) -> Observation:
        """Apply ``command`` for one control period, then observe.

        The arm's Cartesian velocity controller runs at the physics rate (like a
        real arm's internal servo loop): the joint velocities that realise the
        commanded twist are recomputed from the current Jacobian every
        physics step, so a constant twist integrates to the screw motion it
        describes.
        """
        self.apply(command)
        m, d = self.model, self.data
        h = m.opt.timestep
        zero = not np.any(command.arm_twist)
        for _ in range(self.config.n_substeps):
            qd = np.zeros(6) if zero else self._arm_joint_velocities(command, h)
            self.arm.apply(qd, h)
            if self.substep_hook is not None:
                self.substep_hook(self)
            mujoco.mj_step(m, d)
        return self.observe()

    def _arm_joint_velocities(self, command: Command, dt: float) -> np.ndarray:
        frame = (
            ("camera", self.camera_ids["hand"])
            if command.arm_frame is TwistFrame.CAMERA
            else ("site", self._tcp_site)
        )
        return self.arm.joint_velocities(command.arm_twist, frame, dt)

    def apply(self, command: Command) -> None:
        """Set base and gripper controls from a Command (the arm is servoed in step)."""
        if not isinstance(command, Command):
            raise ConfigError(f"step() needs a servo.interfaces.Command, got {type(command)}")
        m, d = self.model, self.data
        if self.scene.mobile:
            vx, vy, wz = command.base_twist
            yaw = d.qpos[self._base_qadr[2]]
            c, s = math.cos(yaw), math.sin(yaw)
            d.ctrl[self._base_act] = (c * vx - s * vy, s * vx + c * vy, wz)
        elif np.any(command.base_twist):
            raise ConfigError("Command.base_twist must be zero on the pedestal scene")
        if command.gripper_closure is not None:
            d.ctrl[self._grip_act] = command.gripper_closure * GRIPPER_MAX_CLOSURE
        if command.grip_force is not None:
            f = min(command.grip_force, GRIPPER_MAX_FORCE)
            m.actuator_forcerange[self._grip_act] = (-f, f)

    # ---------------------------------------------------------------- observe
    def camera_model(
        self, name: str, width: int | None = None, height: int | None = None
    ) -> CameraModel:
        self._check_camera(name)
        w, h = self._image_size(name, width, height)
        return camera_model(self.model, self.camera_ids[name], w, h)

    def _image_size(self, name: str, width: int | None, height: int | None) -> tuple[int, int]:
        if name == "external":
            dw, dh = self.config.external_width, self.config.external_height
        else:
            dw, dh = self.config.camera_width, self.config.camera_height
        return int(width or dw), int(height or dh)

    def render(
        self, name: str, width: int | None = None, height: int | None = None, noise: bool = True
    ) -> np.ndarray:
        """(H, W, 3) uint8 RGB image of camera ``name``; pixel noise if configured."""
        self._check_camera(name)
        w, h = self._image_size(name, width, height)
        img = self._renderers.render(self.data, self.camera_ids[name], w, h)
        std = self.config.randomization.camera_noise
        if noise and std > 0:
            img = np.clip(img + self._noise_rng.normal(0.0, std, img.shape), 0, 255)
            img = img.astype(np.uint8)
        return img

    def observe(self, cameras: tuple[str, ...] | None = None) -> Observation:
        """The robot's sensing now: images of ``cameras`` (default observe_cameras)."""
        d = self.data
        cams = self.observe_cameras if cameras is None else cameras
        T_world_base = self.T_world_base()
        T_base_world = invert(T_world_base)
        frames = {}
        for name in cams:
            img = self.render(name)
            frames[name] = CameraFrame(
                name,
                img,
                self.camera_model(name),
                T_base_world @ self.T_world_camera(name),
                self.time,
            )
        q_f = d.qpos[self._finger_qadr]
        T_world_ee = transform(
            d.site_xmat[self._tcp_site].reshape(3, 3), d.site_xpos[self._tcp_site]
        )
        return Observation(
            t=self.time,
            frames=frames,
            arm_q=self.arm.q,
            arm_qd=d.qvel[self.arm.dof_adr].copy(),
            gripper_opening=float(GRIPPER_MAX_CLOSURE - q_f.sum()),
            gripper_force=float(d.actuator_force[self._grip_act]),
            T_odom_base=invert(self._T_world_odom) @ T_world_base,
            T_base_ee=T_base_world @ T_world_ee,
        )

    def set_prop_pose(self, name: str, xy, yaw: float, lift: float = 0.0) -> None:
        """Place a prop upright, at rest, ``lift`` [m] above the table top.

        xy (2,) [m] in the table-top frame, yaw [rad]. For resets and for
        kinematic movers (scripted sequences); it is not a grasp.
        """
        if name not in self._prop_body:
            raise ConfigError(
                f"unknown prop '{name}' in this scene; props: {', '.join(self._prop_body)}"
            )
        m, d = self.model, self.data
        adr = self._prop_qadr[name]
        z = self._table_top_z + self.scene.props[name].half_height + 2e-4 + lift
        d.qpos[adr : adr + 3] = (self._table_xy[0] + xy[0], self._table_xy[1] + xy[1], z)
        d.qpos[adr + 3 : adr + 7] = _yaw_quat(yaw)
        dof = m.jnt_dofadr[m.body_jntadr[self._prop_body[name]]]
        d.qvel[dof : dof + 6] = 0.0

    def place_prop(self, name: str, T_world_obj: np.ndarray) -> None:
        """Put a prop at any 6-DOF pose (4, 4), at rest, and update the kinematics.

        For scripted evaluation sequences that are rendered without stepping
        the physics (a levitating prop would fall once stepped).
        """
        if name not in self._prop_body:
            raise ConfigError(
                f"unknown prop '{name}' in this scene; props: {', '.join(self._prop_body)}"
            )
        T = np.asarray(T_world_obj, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"place_prop: T_world_obj must be a finite (4, 4) pose, got {T}")
        adr = self._prop_qadr[name]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, T[:3, :3].reshape(-1))
        self.data.qpos[adr : adr + 3] = T[:3, 3]
        self.data.qpos[adr + 3 : adr + 7] = quat
        mujoco.mj_kinematics(self.model, self.data)

    def place_camera(
        self, name: str, T_world_cam: np.ndarray, fovy_deg: float | None = None
    ) -> None:
        """Move a fixed camera (``standalone``, ``external``) to an OpenCV pose (4, 4).

        Scripted evaluation only; the hand camera moves with the arm.
        """
        self._check_camera(name)
        cam = self.camera_ids[name]
        if self.model.cam_bodyid[cam] != 0:
            raise ConfigError(f"place_camera: camera '{name}' is carried by a body; move the robot")
        T = np.asarray(T_world_cam, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"place_camera: T_world_cam must be a finite (4, 4) pose, got {T}")
        R_world_mjcam = mujoco_from_opencv_rotation(T[:3, :3])
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R_world_mjcam.reshape(-1))
        self.model.cam_pos[cam] = T[:3, 3]
        self.model.cam_quat[cam] = quat
        if fovy_deg is not None:
            self.model.cam_fovy[cam] = fovy_deg
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def apply_prop_force(self, name: str, force_world_n) -> None:
        """Push a prop with an external force (3,) [N] at its centre of mass, world frame.

        The force stays applied through the following steps until changed
        (zero removes it): a scripted disturbance such as a person pulling
        the object out of the gripper. Ground-truth side of the simulation.
        """
        b = self._prop_body_id(name)
        f = np.asarray(force_world_n, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ConfigError(f"apply_prop_force: force must be a finite (3,) vector [N], got {f}")
        self.data.xfrc_applied[b, :3] = f
        self.data.xfrc_applied[b, 3:] = 0.0

    def prop_velocity(self, name: str) -> np.ndarray:
        """(6,) linear [m/s] and angular [rad/s] velocity of a prop, world frame (ground truth)."""
        b = self._prop_body_id(name)
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, b, res, 0)
        return np.concatenate([res[3:], res[:3]])

    def set_prop_mass(self, name: str, mass_kg: float) -> None:
        """Change a prop's mass [kg] (its inertia scaled alike), e.g. a heavy filled package."""
        b = self._prop_body_id(name)
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise ConfigError(f"set_prop_mass: mass must be > 0 kg, got {mass_kg}")
        scale = mass_kg / self.model.body_mass[b]
        self.model.body_mass[b] = mass_kg
        self.model.body_inertia[b] *= scale
        # the derived constants, computed at qpos0 on scratch data (not the state)
        mujoco.mj_setConst(self.model, self._scratch)

    def prop_mass(self, name: str) -> float:
        """A prop's mass [kg] (ground truth)."""
        return float(self.model.body_mass[self._prop_body_id(name)])

    def _prop_body_id(self, name: str) -> int:
        if name not in self._prop_body:
            raise ConfigError(
                f"unknown prop '{name}' in this scene; props: {', '.join(self._prop_body)}"
            )
        return self._prop_body[name]

    def scale_lights(self, factor: float) -> None:
        """Scale every light's diffuse intensity from the scene's own (1 = as built)."""
        if not (factor >= 0 and math.isfinite(factor)):
            raise ConfigError(f"scale_lights: factor must be >= 0, got {factor}")
        self.model.light_diffuse[:] = self._light_diffuse * factor

    @property
    def table_top_z(self) -> float:
        """Height of the dinner table's top surface [m] (ground truth)."""
        return self._table_top_z

    # ----------------------------------------------------------- ground truth
    def T_world_base(self) -> np.ndarray:
        b = self._base_body
        return transform(self.data.xmat[b].reshape(3, 3), self.data.xpos[b])

    def T_world_camera(self, name: str) -> np.ndarray:
        """Ground-truth OpenCV camera pose (4, 4) in the world."""
        self._check_camera(name)
        return camera_pose_world(self.data, self.camera_ids[name])

    def T_world_prop(self, name: str) -> np.ndarray:
        """Ground-truth pose (4, 4) of a prop's object frame in the world."""
        if name not in self._prop_body:
            raise ConfigError(
                f"unknown prop '{name}' in this scene; props: {', '.join(self._prop_body)}"
            )
        b = self._prop_body[name]
        return transform(self.data.xmat[b].reshape(3, 3), self.data.xpos[b])

    def T_world_tcp(self) -> np.ndarray:
        s = self._tcp_site
        return transform(self.data.site_xmat[s].reshape(3, 3), self.data.site_xpos[s])

    @property
    def prop_names(self) -> tuple[str, ...]:
        return tuple(self._prop_body)

    def segmentation(
        self, name: str, width: int | None = None, height: int | None = None
    ) -> np.ndarray:
        """(H, W) int: index into prop_names of the prop seen at each pixel, -1 elsewhere."""
        self._check_camera(name)
        w, h = self._image_size(name, width, height)
        seg = self._renderers.render(self.data, self.camera_ids[name], w, h, segmentation=True)
        geom_ids, obj_types = seg[..., 0], seg[..., 1]
        lut = np.full(self.model.ngeom + 1, -1, dtype=np.int32)
        for i, name_ in enumerate(self.prop_names):
            lut[list(self._prop_geoms[name_])] = i
        labels = lut[np.where(obj_types == int(mujoco.mjtObj.mjOBJ_GEOM), geom_ids, -1)]
        return labels

    def contacts(self) -> list[Contact]:
        """Active contacts now (ground truth).

        mj_step leaves no contact list behind, so they are recomputed on a
        scratch copy of the state: querying never perturbs the trajectory.
        """
        m, d = self.model, self._scratch
        mujoco.mj_copyData(d, m, self.data)
        mujoco.mj_forward(m, d)
        out = []
        force = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, force)
            out.append(
                Contact(m.geom(c.geom1).name, m.geom(c.geom2).name, c.pos.copy(), float(force[0]))
            )
        return out

    def close(self) -> None:
        self._renderers.close()
