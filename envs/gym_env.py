"""Gymnasium environments of the testbed's tasks, registered as ``servo/...-v0``.

``gymnasium.make("servo/Fetch-v0")`` (the living room: bring the target from the
dinner table), ``gymnasium.make("servo/AlignTrack-v0")`` (the pedestal arm keeps
its gripper at the pre-grasp of an object that moves) and
``gymnasium.make("servo/Slip-v0", scenario="stable"|"pull"|"heavy")`` (the pedestal
arm carries the object 15 cm and puts it down; a person may pull it away, or it is
heavy) build the same scenes, from the same seeds, as ``servo eval
fetch|align_track|slip``; the reward and the termination come from the task's
judge on ground truth. ``servo/Scene-v0`` is the bare living room (no task:
reward 0, truncated at the time limit).

Action (10,) in [-1, 1]: base twist (vx, vy, wz) in the base frame over
``BASE_TWIST_LIMIT``, hand-camera twist (v, w) over ``ARM_TWIST_LIMIT``, gripper
closure from -1 (open) to 1 (closed); on the pedestal (AlignTrack) (7,), without
the base twist; Slip (8,): AlignTrack's and the grip force bound from -1 (1 N) to 1
(``GRIPPER_MAX_FORCE``). Observation: the task camera's image
(H, W, 3) uint8 and proprioception, each bounded by its physics (joint ranges,
twice the joints' velocity limits, a joint
without limits wrapped to [-pi, pi], the gripper's travel, the room's extent).

Rewards:
* ``sparse`` (default): 1 on the step the judge declares success, else 0.
* ``shaped``: the sparse reward plus the potential-based term
  F = Φ(s') − Φ(s) [Ng, Harada & Russell 1999], which leaves the optimal policy
  unchanged: Fetch Φ = −(gripper–target distance [m]) + 5 × (target lift [m], capped at
  the task's lift height); AlignTrack Φ = −(position error [m] + 0.05 m/rad × rotation
  error [rad]) to the pre-grasp; Slip Φ = −(gripper–object distance [m]) − (the object's
  horizontal distance to its place [m]; not in ``pull``).

Slip's success: ``stable`` and ``heavy``, the object put down on the table within 2 cm
of its place (15 cm along the base's y from its start) with the fingers off it;
``pull``, the fingers let go while the person pulls (the object in the person's hand,
not on the floor). It fails when the object falls below the table top.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.config import SceneConfig
from envs.dm_env_adapter import ARM_TWIST_LIMIT, BASE_TWIST_LIMIT, flat_observation
from envs.robot import ARM_MAX_VELOCITY, GRIPPER_MAX_CLOSURE, GRIPPER_MAX_FORCE
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.se3 import invert
from servo.interfaces import Command, TwistFrame

REWARDS = ("sparse", "shaped")
ROOM_HALF_EXTENT_M = 10.0  # the base's x, y stay within this of the room's origin [m]
LIFT_WEIGHT = 5.0  # Fetch's potential per metre of lift
ROTATION_WEIGHT_M_RAD = 0.05  # AlignTrack's potential: metres per radian of rotation error


MIN_GRIP_FORCE_N = 1.0  # the grip force bound at action -1 (Slip) [N]


def action_size(mobile: bool = True, grip_force: bool = False) -> int:
    """The action's length: base twist (3, mobile), arm twist (6), closure, grip force."""
    return (3 if mobile else 0) + 7 + (1 if grip_force else 0)


def command_from_normalised(
    action: np.ndarray, mobile: bool = True, grip_force: bool = False
) -> Command:
    """A Command from an action in [-1, 1] (clipped into it): (10,) on the mobile base,
    (7,) = arm twist and gripper on the pedestal (``mobile`` False), and the grip force
    bound last where ``grip_force`` (from MIN_GRIP_FORCE_N to GRIPPER_MAX_FORCE)."""
    n = action_size(mobile, grip_force)
    a = np.clip(np.asarray(action, dtype=float).reshape(n), -1.0, 1.0)
    if not mobile:
        a = np.concatenate([np.zeros(3), a])
    force = None
    if grip_force:
        force = MIN_GRIP_FORCE_N + (a[10] + 1.0) / 2.0 * (GRIPPER_MAX_FORCE - MIN_GRIP_FORCE_N)
    return Command(
        base_twist=a[:3] * BASE_TWIST_LIMIT,
        arm_twist=a[3:9] * ARM_TWIST_LIMIT,
        arm_frame=TwistFrame.CAMERA,
        gripper_closure=float((a[9] + 1.0) / 2.0),
        grip_force=None if force is None else float(force),
    )


class _ServoEnv(gym.Env):
    """What the tasks' environments share: the spaces, stepping, rendering."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    camera = "hand"
    view = "external"  # what render() shows
    mobile = True  # the action holds a base twist
    grip_force = False  # the action holds the grip force bound

    def __init__(self, reward: str = "sparse", render_mode: str | None = None) -> None:
        if reward not in REWARDS:
            raise ConfigError(f"unknown reward '{reward}'; rewards: {', '.join(REWARDS)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"unknown render_mode '{render_mode}'; modes: rgb_array or None")
        self.reward_kind, self.render_mode = reward, render_mode
        self.sim = Simulation(self._scene(0), observe_cameras=(self.camera,))
        self.sim.reset(0)
        self.observation_space = self._observation_space()
        n = action_size(self.mobile, self.grip_force)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        self._potential = 0.0

    # -- what a task defines ----------------------------------------------------------
    def _scene(self, seed: int) -> SceneConfig:
        raise NotImplementedError

    def _start(self, seed: int):
        """Set the task's state up after the reset (the judge, the target pose); a new
        Observation where it moved a camera, else None."""

    def _before_step(self) -> None:
        """Move what the task moves before the physics step (e.g. the object)."""

    def _judge(self) -> tuple[bool, bool, float]:
        """(success now, failed for good, potential Φ) after a step."""
        return False, False, 0.0

    time_limit_s = 30.0

    # -- the environment -----------------------------------------------------------------
    def _observation_space(self) -> spaces.Dict:
        m = self.sim.physics.named.model
        q_range = np.array([m.jnt_range[j] for j in self.sim.robot.names.arm_joints])
        # a joint without limits turns freely: its angle is reported wrapped to [-pi, pi]
        self._wrapped = ~np.array([m.jnt_limited[j] for j in self.sim.robot.names.arm_joints])
        self._wrapped = self._wrapped.astype(bool).reshape(6)
        q_range[self._wrapped] = (-math.pi, math.pi)
        qd_max = 2.0 * np.asarray(ARM_MAX_VELOCITY, dtype=np.float64)
        cam = self.sim.camera_model(self.camera)
        room = ROOM_HALF_EXTENT_M
        return spaces.Dict(
            {
                "image": spaces.Box(0, 255, (cam.height, cam.width, 3), np.uint8),
                "arm_q": spaces.Box(q_range[:, 0], q_range[:, 1], (6,), np.float64),
                "arm_qd": spaces.Box(-qd_max, qd_max, (6,), np.float64),
                "gripper_opening": spaces.Box(0.0, GRIPPER_MAX_CLOSURE, (1,), np.float64),
                "base_pose": spaces.Box(
                    np.array([-room, -room, -math.pi]),
                    np.array([room, room, math.pi]),
                    (3,),
                    np.float64,
                ),
            }
        )

    def _observation(self, obs) -> dict:
        flat = flat_observation(obs, self.camera)
        q = flat["arm_q"]
        q[self._wrapped] = np.angle(np.exp(1j * q[self._wrapped]))
        space = self.observation_space
        # rounding at the bounds only (a joint at its limit, the yaw at ±pi)
        for key in ("arm_q", "arm_qd", "gripper_opening", "base_pose"):
            flat[key] = np.clip(flat[key], space[key].low, space[key].high)
        return flat

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31))
        scene = self._scene(episode_seed)
        if scene != self.sim.config:  # a task's scene changes with the seed
            self.sim.close()
            self.sim = Simulation(scene, observe_cameras=(self.camera,))
        obs = self.sim.reset(episode_seed)
        obs = self._start(episode_seed) or obs
        self._potential = self._judge()[2]
        return self._observation(obs), {"seed": episode_seed}

    def step(self, action):
        self._before_step()
        obs = self.sim.step(command_from_normalised(action, self.mobile, self.grip_force))
        success, failed, potential = self._judge()
        reward = float(success)
        if self.reward_kind == "shaped":
            reward += potential - self._potential
        self._potential = potential
        truncated = self.sim.time >= self.time_limit_s - 1e-9
        info = {"success": success, "sim_time_s": self.sim.time}
        return self._observation(obs), float(reward), bool(success or failed), truncated, info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.sim.render(self.view)
        return None

    def close(self) -> None:
        self.sim.close()


class SceneEnv(_ServoEnv):
    """The living room without a task: reward 0, truncated at ``time_limit`` [s]."""

    def __init__(
        self,
        config: SceneConfig | None = None,
        time_limit: float = 30.0,
        render_mode: str | None = None,
    ) -> None:
        self.config, self.time_limit_s = config or SceneConfig(), float(time_limit)
        super().__init__("sparse", render_mode)

    def _scene(self, seed: int) -> SceneConfig:
        return self.config


# kept for the earlier name
ServoGymEnv = SceneEnv


class FetchEnv(_ServoEnv):
    """servo/Fetch-v0: the fetch task's scene per seed, its judge's success and failure
    (a prop knocked off the table ends the episode), within the task's time limit."""

    def __init__(self, task=None, reward: str = "sparse", render_mode: str | None = None):
        from envs.tasks.fetch import FetchTaskConfig

        self.task = task or FetchTaskConfig()
        self.time_limit_s = float(self.task.time_limit)
        super().__init__(reward, render_mode)

    def _scene(self, seed: int) -> SceneConfig:
        from envs.tasks.fetch import fetch_scene

        return fetch_scene(self.task, seed)

    def _start(self, seed: int) -> None:
        from envs.tasks.fetch import FetchJudge

        self.judge = FetchJudge(self.sim, self.task)

    def _judge(self) -> tuple[bool, bool, float]:
        judge = getattr(self, "judge", None)
        if judge is None:
            return False, False, 0.0
        judge.update()
        target = self.sim.T_world_prop(self.task.target)[:3, 3]
        distance = float(np.linalg.norm(self.sim.T_world_tcp()[:3, 3] - target))
        lift = min(max(target[2] - judge.z_rest, 0.0), self.task.lift_height)
        return judge.success(), bool(judge.knocked_off()), -distance + LIFT_WEIGHT * lift


class AlignTrackEnv(_ServoEnv):
    """servo/AlignTrack-v0: the pedestal arm keeps the gripper at the pre-grasp of an
    object that moves on the table (the align_track task's motion per seed); success on
    each step within 1 cm and 3° of it; truncated when the motion ends. The observed
    camera is the stand-alone tripod's."""

    camera = "standalone"
    view = "standalone"
    mobile = False

    def __init__(self, task=None, reward: str = "sparse", render_mode: str | None = None):
        from envs.tasks.align_track import AlignTrackTask

        self.task = task or AlignTrackTask()
        self.time_limit_s = float(self.task.still_s + self.task.move_s)
        super().__init__(reward, render_mode)

    def _scene(self, seed: int) -> SceneConfig:
        from envs.tasks.align_track import align_track_setup

        scene, self.motion = align_track_setup(self.task, seed)
        return scene

    def _start(self, seed: int):
        from envs.tasks.align_track import place_tripod
        from servo.grasp import choose_grasp, predefined_grasps
        from servo.objects import object_model

        place_tripod(self.sim, self.task.prop)
        T_world_base = self.sim.T_world_base()
        T_base_obj = invert(T_world_base) @ self.sim.T_world_prop(self.task.prop)
        T_base_ee = invert(T_world_base) @ self.sim.T_world_tcp()
        grasps = predefined_grasps(object_model(self.task.prop))
        grasp = choose_grasp(grasps, T_base_obj, T_base_ee) or grasps[0]
        self.T_obj_ee = grasp.T_obj_pregrasp
        return self.sim.observe()  # through the camera on its tripod

    def _before_step(self) -> None:
        x, y, yaw = self.motion.pose(self.sim.time + self.sim.config.control_period)
        self.sim.set_prop_pose(self.task.prop, (x, y), yaw)

    def _judge(self) -> tuple[bool, bool, float]:
        from envs.tasks.align_track import WITHIN_DEG, WITHIN_M
        from servo.mission.align_track import pose_error_m_deg

        T_obj_ee = getattr(self, "T_obj_ee", None)
        if T_obj_ee is None:
            return False, False, 0.0
        desired = self.sim.T_world_prop(self.task.prop) @ T_obj_ee
        error_m, error_deg = pose_error_m_deg(desired, self.sim.T_world_tcp())
        success = error_m < WITHIN_M and error_deg < WITHIN_DEG
        return success, False, -(error_m + ROTATION_WEIGHT_M_RAD * math.radians(error_deg))

    def step(self, action):
        obs, reward, _, truncated, info = super().step(action)
        return obs, reward, False, truncated, info  # holding the pose does not end it


class SlipEnv(_ServoEnv):
    """servo/Slip-v0: the slip task's scene and disturbance per seed (``scenario``:
    stable, pull or heavy); success and failure as in the module docstring, within the
    task's ``max_time_s``. The observed camera is the stand-alone tripod's."""

    camera = "standalone"
    view = "standalone"
    mobile = False
    grip_force = True

    def __init__(
        self,
        task=None,
        scenario: str | None = None,
        reward: str = "sparse",
        render_mode: str | None = None,
    ):
        from envs.tasks.slip import SlipTask

        self.task = task or SlipTask(scenario=scenario or "stable")
        if scenario is not None and scenario != self.task.scenario:
            raise ConfigError(
                f"SlipEnv: scenario {scenario!r} but the task's {self.task.scenario!r}"
            )
        self.time_limit_s = float(self.task.max_time_s)
        super().__init__(reward, render_mode)

    def _scene(self, seed: int) -> SceneConfig:
        from envs.tasks.slip import slip_setup

        scene, self.dist = slip_setup(self.task, seed)
        return scene

    def _start(self, seed: int):
        from envs.tasks.slip import SlipStage
        from servo.mission.carry import CarryConfig

        self.stage = SlipStage(self.sim, self.task, self.dist, CarryConfig().place_offset_m)
        return self.sim.observe()  # through the camera on its tripod

    def _before_step(self) -> None:
        self.stage.script(self.sim)

    def _judge(self) -> tuple[bool, bool, float]:
        from envs.tasks.slip import PLACED_M

        stage = getattr(self, "stage", None)
        if stage is None:
            return False, False, 0.0
        sim, prop = self.sim, self.task.prop
        obj = sim.T_world_prop(prop)[:3, 3]
        free = not sim.fingers_touch(prop)
        fell = obj[2] < stage.start[2] - 0.05
        reach = float(np.linalg.norm(sim.T_world_tcp()[:3, 3] - obj))
        if self.task.scenario == "pull":
            return stage.onset is not None and free and not fell, bool(fell), -reach
        off_place = float(np.linalg.norm(obj[:2] - stage.place[:2]))
        placed = abs(obj[2] - stage.start[2]) < 0.01 and off_place < PLACED_M
        return bool(placed and free), bool(fell), -reach - off_place
