"""Run a scene: seeded reset, 40 ms control steps, observations, ground truth.

:class:`Simulation` is the robot interface ``servo`` talks to (through
:class:`servo.interfaces.Observation` and :class:`servo.interfaces.Command`)
plus the ground truth that only oracles and evaluation may read. It composes
the scene's entities (envs.robot.Robot, envs.props.Prop: each owns its MJCF
subtree and, bound to the compiled model, its joints and bodies) and draws
each reset's randomisation with envs.randomize.SceneRandomizer from the seed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import mujoco
import numpy as np

from envs import rendering
from envs.cameras import camera_id, camera_model, mujoco_from_opencv_rotation
from envs.conditions import ConditionsState
from envs.config import SceneConfig
from envs.ground_truth import GroundTruth
from envs.props import Prop
from envs.randomize import SceneRandomizer, hue_shifted
from envs.robot import planar_transform
from envs.scene import Scene, build_scene
from servo.errors import ConfigError
from servo.geometry.boxes import OrientedBox
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert
from servo.interfaces import CameraFrame, Command, Observation

CONDITIONS_STREAM = 0xC0D1  # the appearance conditions' random stream, beside the seed's
SETTLE_TIME_S = 0.2  # physics run after placing the props, before t = 0


class Simulation(GroundTruth):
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
        self.robot = self.scene.robot
        self.robot.bind(m, self.data)
        self.arm = self.robot.arm
        self.props: dict[str, Prop] = self.scene.props
        for prop in self.props.values():
            prop.bind(m, self.data)
        self._tex_original = {n: p.texture_view().copy() for n, p in self.props.items()}
        self.person = None  # envs.person.RoomPerson where the scene has one
        if self.scene.person:
            from envs.person import RoomPerson

            self.person = RoomPerson(m, self.data)
        robot_root = m.body_rootid[self.robot.base_body]
        self._robot_geoms = np.flatnonzero(m.body_rootid[m.geom_bodyid] == robot_root)
        # the finger geoms bear their joints' names
        self._finger_geoms = np.array([m.geom(n).id for n in self.robot.names.finger_joints])
        self.randomizer = SceneRandomizer(self.config, m.nlight)
        self.appearance = ConditionsState(self.config.conditions, np.random.default_rng(0))
        self._light_factor = 1.0
        self._light_diffuse = m.light_diffuse.copy()
        self._light_drawn = m.light_diffuse.copy()  # this episode's lights, before any event
        self._ambient_drawn, self._specular_drawn = m.light_ambient.copy(), m.light_specular.copy()
        self._headlight_drawn = (m.vis.headlight.ambient.copy(), m.vis.headlight.diffuse.copy())
        self._body_mass, self._body_inertia = m.body_mass.copy(), m.body_inertia.copy()
        self._table_top_z = float(self.physics.named.data.site_xpos["table_top"][2])
        self._table_xy = self.physics.named.data.site_xpos["table_top"][:2].copy()
        self._renderers = rendering.RendererPool(m)
        self._scratch = mujoco.MjData(m)
        self._noise_rng = np.random.default_rng(0)
        self._T_world_odom = np.eye(4)
        # an envs.timing.Stopwatch that the renders and physics steps add to, or None
        self.timing = None
        # A scripted disturbance run before every physics step (e.g. a person
        # pulling a prop with apply_prop_force); None: nothing. reset clears it.
        self.substep_hook: Callable[[Simulation], None] | None = None
        # envs.room_depth.RoomDepth once enable_depth has named cameras; their frames carry depth
        self.room_depth = None
        self.depth_cameras: frozenset[str] = frozenset()
        self.reset(0)

    # ------------------------------------------------------------------ setup
    def enable_depth(self, cameras: tuple[str, ...], seed: int = 0) -> None:
        """The frames of ``cameras`` (the room's) carry depth from now on (envs.room_depth)."""
        from envs.room_depth import RoomDepth

        for name in cameras:
            self._check_camera(name)
        self.room_depth = self.room_depth or RoomDepth(self, seed)
        self.depth_cameras = frozenset(cameras)

    def _check_camera(self, name: str) -> None:
        if name not in self.scene.cameras:
            raise ConfigError(f"unknown camera '{name}'; cameras: {', '.join(self.scene.cameras)}")

    def reset(self, seed: int) -> Observation:
        """Restart the scene; everything random is drawn from ``seed``."""
        draw = self.randomizer.draw(np.random.default_rng(seed))
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)  # also clears the applied forces
        self.substep_hook = None
        self.robot.reset(self.config.robot_start)
        if self.scene.mobile:
            self._T_world_odom = planar_transform(*self.config.robot_start)
        if not np.array_equal(m.body_mass, self._body_mass):  # set_prop_mass undone
            m.body_mass[:], m.body_inertia[:] = self._body_mass, self._body_inertia
            mujoco.mj_setConst(m, self._scratch)
        # Props, upright on the table.
        for name, (x, y, yaw) in draw.prop_poses.items():
            self.set_prop_pose(name, (x, y), yaw, lift=3e-4)
        # Lights and textures.
        m.light_diffuse[:] = self._light_diffuse * np.asarray(draw.light_scale).reshape(-1, 1)
        for name, original in self._tex_original.items():
            self.set_prop_texture(name, hue_shifted(original[..., :3], draw.texture_hue_deg[name]))
        self._noise_rng = np.random.default_rng(draw.noise_seed)
        # the appearance conditions on a stream of their own: the scene's draw is unchanged
        self._light_drawn = m.light_diffuse.copy()
        self.appearance = ConditionsState(
            self.config.conditions, np.random.default_rng([seed, CONDITIONS_STREAM])
        )
        self._dim_lights(1.0)  # an event of the last episode ends with it
        if self.person is not None:
            self.person.reset(self.config.person)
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

    def set_prop_texture(self, name: str, rgb: np.ndarray) -> None:
        """Replace a prop's texture atlas (H, W, 3) uint8 RGB, same size, on every renderer.

        Lasts until the next reset, which restores (or hue-shifts) the original.
        """
        prop = self._prop(name)
        view = prop.texture_view()
        rgb = np.asarray(rgb)
        if rgb.shape != view.shape[:2] + (3,):
            raise ConfigError(
                f"texture of '{name}' must have shape {view.shape[:2] + (3,)}, got {rgb.shape}"
            )
        if not np.array_equal(view[..., :3], rgb):
            view[..., :3] = rgb
            self._renderers.upload_texture(prop.tex_id)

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
        t0 = time.perf_counter()
        if self.person is not None:
            self.person.update(self.time)
        for _ in range(self.config.n_substeps):
            qd = np.zeros(6) if zero else self.robot.arm_joint_velocities(command, h)
            self.arm.apply(qd, h)
            if self.substep_hook is not None:
                self.substep_hook(self)
            mujoco.mj_step(m, d)
        if self.timing is not None:
            self.timing.seconds["physics"] += time.perf_counter() - t0
        factor = self.appearance.light_factor(self.time)
        if factor != self._light_factor:  # a light event starts or ends
            self._dim_lights(factor)
        return self.observe()

    def apply(self, command: Command) -> None:
        """Set base and gripper controls from a Command (the arm is servoed in step)."""
        self.robot.apply(command)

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
        t0 = time.perf_counter()
        img = self._renderers.render(self.data, self.camera_ids[name], w, h)
        if self.timing is not None:
            self.timing.seconds["render"] += time.perf_counter() - t0
        if noise and self.appearance.conditions.touches_images:
            focal = camera_model(self.model, self.camera_ids[name], w, h).K[0, 0]
            img = self.appearance.apply(img, self.time, focal, self._camera_velocity(name))
        std = self.config.randomization.camera_noise
        if noise and std > 0:
            img = np.clip(img + self._noise_rng.normal(0.0, std, img.shape), 0, 255)
            img = img.astype(np.uint8)
        return img

    def _depth(self, name: str) -> np.ndarray:
        t0 = time.perf_counter()
        z = self.room_depth.depth(name)
        if self.timing is not None:
            self.timing.seconds["render"] += time.perf_counter() - t0
        return z

    def _robot_boxes_world(self) -> tuple[np.ndarray, np.ndarray]:
        """The robot's own geoms as boxes (each geom's bounding box), world frame: poses
        (G, 4, 4) and half extents (G, 3) [m] — what its kinematic model at its measured
        joint angles and its odometry place (odometry is exact here), for a tracker that
        looks at the robot from outside."""
        m, d, g = self.model, self.data, self._robot_geoms
        T = np.tile(np.eye(4), (len(g), 1, 1))
        T[:, :3, :3] = d.geom_xmat[g].reshape(-1, 3, 3)
        T[:, :3, 3] = d.geom_xpos[g] + np.einsum("gij,gj->gi", T[:, :3, :3], m.geom_aabb[g, :3])
        return T, np.maximum(m.geom_aabb[g, 3:], 1e-4)

    def _camera_velocity(self, name: str) -> np.ndarray:
        """(6,) (ω, v) of camera ``name`` in its OpenCV frame [rad/s, m/s] (ground truth:
        the image formation's, for the motion blur)."""
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_ids[name], vel, 1
        )
        flip = np.array([1.0, -1.0, -1.0])  # MuJoCo's camera looks along -z with y up
        return np.concatenate([vel[:3] * flip, vel[3:] * flip])

    def observe(self, cameras: tuple[str, ...] | None = None) -> Observation:
        """The robot's sensing now: images of ``cameras`` (default observe_cameras).

        A frame's ``T_base_cam`` is the camera's pose in the robot's base frame, except
        for the room's cameras (``room0`` ...), calibrated in the room (world) frame.
        """
        d = self.data
        cams = self.observe_cameras if cameras is None else cameras
        T_world_base = self.T_world_base()
        T_base_world = invert(T_world_base)
        frames = {}
        robot_boxes = self._robot_boxes_world() if self.depth_cameras.intersection(cams) else None
        for name in cams:
            img = self.render(name)
            T_world_cam = self.T_world_camera(name)
            frames[name] = CameraFrame(
                name,
                img,
                self.camera_model(name),
                # the room's cameras are calibrated in the room; the others in the base
                T_world_cam if name.startswith("room") else T_base_world @ T_world_cam,
                self.time,
                occluders=_boxes_in(robot_boxes, T_world_cam) if name in self.depth_cameras else (),
                depth=self._depth(name) if name in self.depth_cameras else None,
            )
        T_world_ee = self.robot.T_world_tcp()
        return Observation(
            t=self.time,
            frames=frames,
            arm_q=self.arm.q,
            arm_qd=d.qvel[self.arm.dof_adr].copy(),
            gripper_opening=self.robot.gripper_opening,
            gripper_force=self.robot.gripper_force,
            T_odom_base=invert(self._T_world_odom) @ T_world_base,
            T_base_ee=T_base_world @ T_world_ee,
        )

    def set_prop_pose(self, name: str, xy, yaw: float, lift: float = 0.0) -> None:
        """Place a prop upright, at rest, ``lift`` [m] above the table top.

        xy (2,) [m] in the table-top frame, yaw [rad]. For resets and for
        kinematic movers (scripted sequences); it is not a grasp.
        """
        prop = self._prop(name)
        z = self._table_top_z + prop.half_height + 2e-4 + lift
        prop.set_upright((self._table_xy[0] + xy[0], self._table_xy[1] + xy[1], z), yaw)

    def place_prop(self, name: str, T_world_obj: np.ndarray) -> None:
        """Put a prop at any 6-DOF pose (4, 4), at rest, and update the kinematics.

        For scripted evaluation sequences that are rendered without stepping
        the physics (a levitating prop would fall once stepped).
        """
        prop = self._prop(name)
        T = np.asarray(T_world_obj, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"place_prop: T_world_obj must be a finite (4, 4) pose, got {T}")
        prop.set_pose(T)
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

    def apply_prop_force(self, name: str, force_world_n, torque_world_nm=(0.0, 0.0, 0.0)) -> None:
        """Push a prop with an external force (3,) [N] at its centre of mass and a torque
        (3,) [N m] about it, world frame.

        They stay applied through the following steps until changed (zero removes
        them): a scripted disturbance such as a person pulling the object out of the
        gripper. Ground-truth side of the simulation.
        """
        b = self._prop(name).body_id
        wrench = {"force": force_world_n, "torque": torque_world_nm}
        for what, value in wrench.items():
            v = np.asarray(value, dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ConfigError(f"apply_prop_force: {what} must be a finite (3,) vector, got {v}")
            wrench[what] = v
        self.data.xfrc_applied[b, :3] = wrench["force"]
        self.data.xfrc_applied[b, 3:] = wrench["torque"]

    def prop_velocity(self, name: str) -> np.ndarray:
        """(6,) linear [m/s] and angular [rad/s] velocity of a prop, world frame (ground truth)."""
        return self._prop(name).velocity()

    def set_prop_mass(self, name: str, mass_kg: float) -> None:
        """Change a prop's mass [kg] (its inertia scaled alike), e.g. a heavy filled package."""
        b = self._prop(name).body_id
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise ConfigError(f"set_prop_mass: mass must be > 0 kg, got {mass_kg}")
        scale = mass_kg / self.model.body_mass[b]
        self.model.body_mass[b] = mass_kg
        self.model.body_inertia[b] *= scale
        # the derived constants, computed at qpos0 on scratch data (not the state)
        mujoco.mj_setConst(self.model, self._scratch)

    def prop_mass(self, name: str) -> float:
        """A prop's mass [kg] (ground truth)."""
        return float(self.model.body_mass[self._prop(name).body_id])

    def _prop(self, name: str) -> Prop:
        if name not in self.props:
            raise ConfigError(
                f"unknown prop '{name}' in this scene; props: {', '.join(self.props)}"
            )
        return self.props[name]

    def _dim_lights(self, factor: float) -> None:
        """Every lamp (diffuse, ambient, specular) and the headlight, which stands for the
        room's fill light, at ``factor`` times this episode's drawn intensity."""
        m = self.model
        self._light_factor = factor
        m.light_diffuse[:] = self._light_drawn * factor
        m.light_ambient[:] = self._ambient_drawn * factor
        m.light_specular[:] = self._specular_drawn * factor
        m.vis.headlight.ambient[:] = self._headlight_drawn[0] * factor
        m.vis.headlight.diffuse[:] = self._headlight_drawn[1] * factor

    def scale_lights(self, factor: float) -> None:
        """Scale every light's diffuse intensity from the scene's own (1 = as built)."""
        if not (factor >= 0 and math.isfinite(factor)):
            raise ConfigError(f"scale_lights: factor must be >= 0, got {factor}")
        self.model.light_diffuse[:] = self._light_diffuse * factor
        self._light_drawn = self.model.light_diffuse.copy()

    @property
    def table_top_z(self) -> float:
        """Height of the dinner table's top surface [m] (ground truth)."""
        return self._table_top_z

    def close(self) -> None:
        self._renderers.close()


def _boxes_in(boxes: tuple[np.ndarray, np.ndarray], T_world_cam: np.ndarray) -> tuple:
    """World boxes (poses (G, 4, 4), half extents (G, 3)) as OrientedBoxes in a camera's frame."""
    T_cam_box = invert(T_world_cam) @ boxes[0]
    return tuple(OrientedBox(T, h) for T, h in zip(T_cam_box, boxes[1], strict=True))
