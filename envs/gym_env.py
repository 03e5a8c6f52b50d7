"""Gymnasium environments of the testbed's tasks, registered as ``servo/...-v0``.

``gymnasium.make("servo/Fetch-v0")`` (the living room: bring the target from the
dinner table) and ``gymnasium.make("servo/AlignTrack-v0")`` (the pedestal arm keeps
its gripper at the pre-grasp of an object that moves) build the same scenes, from
the same seeds, as ``servo eval fetch|align_track``; the reward and the termination
come from the task's judge on ground truth. ``servo/Scene-v0`` is the bare living
room (no task: reward 0, truncated at the time limit).

Action (10,) in [-1, 1]: base twist (vx, vy, wz) in the base frame over
``BASE_TWIST_LIMIT``, hand-camera twist (v, w) over ``ARM_TWIST_LIMIT``, gripper
closure from -1 (open) to 1 (closed); on the pedestal (AlignTrack) (7,), without
the base twist. Observation: the task camera's image
(H, W, 3) uint8 and proprioception, each bounded by its physics (joint ranges,
twice the joints' velocity limits, a joint
without limits wrapped to [-pi, pi], the gripper's travel, the room's extent).

Rewards:
* ``sparse`` (default): 1 on the step the judge declares success, else 0.
* ``shaped``: the sparse reward plus the potential-based term
  F = Φ(s') − Φ(s) [Ng, Harada & Russell 1999], which leaves the optimal policy
  unchanged: Fetch Φ = −(gripper–target distance [m]) + 5 × (target lift [m], capped at
  the task's lift height); AlignTrack Φ = −(position error [m] + 0.05 m/rad × rotation
  error [rad]) to the pre-grasp.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.config import SceneConfig
from envs.dm_env_adapter import ARM_TWIST_LIMIT, BASE_TWIST_LIMIT, flat_observation
from envs.robot import ARM_MAX_VELOCITY, GRIPPER_MAX_CLOSURE
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.se3 import invert
from servo.interfaces import Command, TwistFrame

REWARDS = ("sparse", "shaped")
ROOM_HALF_EXTENT_M = 10.0  # the base's x, y stay within this of the room's origin [m]
LIFT_WEIGHT = 5.0  # Fetch's potential per metre of lift
ROTATION_WEIGHT_M_RAD = 0.05  # AlignTrack's potential: metres per radian of rotation error


def command_from_normalised(action: np.ndarray, mobile: bool = True) -> Command:
    """A Command from an action in [-1, 1] (clipped into it): (10,) on the mobile base,
    (7,) = arm twist and gripper on the pedestal (``mobile`` False)."""
    a = np.clip(np.asarray(action, dtype=float).reshape(10 if mobile else 7), -1.0, 1.0)
    if not mobile:
        a = np.concatenate([np.zeros(3), a])
    return Command(
        base_twist=a[:3] * BASE_TWIST_LIMIT,
        arm_twist=a[3:9] * ARM_TWIST_LIMIT,
        arm_frame=TwistFrame.CAMERA,
        gripper_closure=float((a[9] + 1.0) / 2.0),
    )


class _ServoEnv(gym.Env):
    """What the tasks' environments share: the spaces, stepping, rendering."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}
    camera = "hand"
    view = "external"  # what render() shows
    mobile = True  # the action holds a base twist

    def __init__(self, reward: str = "sparse", render_mode: str | None = None) -> None:
        if reward not in REWARDS:
            raise ConfigError(f"unknown reward '{reward}'; rewards: {', '.join(REWARDS)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"unknown render_mode '{render_mode}'; modes: rgb_array or None")
        self.reward_kind, self.render_mode = reward, render_mode
        self.sim = Simulation(self._scene(0), observe_cameras=(self.camera,))
        self.sim.reset(0)
        self.observation_space = self._observation_space()
        self.action_space = spaces.Box(-1.0, 1.0, (10 if self.mobile else 7,), np.float32)
        self._potential = 0.0

    # -- what a task defines ----------------------------------------------------------
    def _scene(self, seed: int) -> SceneConfig:
        raise NotImplementedError

    def _start(self, seed: int) -> None:
        """Set the task's state up after the reset (the judge, the target pose)."""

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
        self._start(episode_seed)
        self._potential = self._judge()[2]
        return self._observation(obs), {"seed": episode_seed}

    def step(self, action):
        self._before_step()
        obs = self.sim.step(command_from_normalised(action, self.mobile))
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

    def _start(self, seed: int) -> None:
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
