"""A dm_env.Environment over :class:`envs.sim.Simulation` (TimeStep, specs).

Action: a flat float64 vector (10,) = base twist (vx, vy, wz) in the base frame,
hand-camera twist (v, w) relative to the base, gripper closure in [0, 1].
Observation: a dict of the hand (or stand-alone) image and proprioception.
Reward is 0 here: tasks define their own.
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_env import specs

from envs.config import SceneConfig
from envs.sim import Simulation
from servo.interfaces import Command, Observation, TwistFrame

BASE_TWIST_LIMIT = np.array([0.6, 0.6, 1.2])  # [m/s, m/s, rad/s]
ARM_TWIST_LIMIT = np.array([0.25, 0.25, 0.25, 1.0, 1.0, 1.0])  # [m/s, rad/s]
ACTION_LOW = np.concatenate([-BASE_TWIST_LIMIT, -ARM_TWIST_LIMIT, [0.0]])
ACTION_HIGH = np.concatenate([BASE_TWIST_LIMIT, ARM_TWIST_LIMIT, [1.0]])


def command_from_action(action: np.ndarray) -> Command:
    """Clip a flat action (10,) into its bounds and make it a Command."""
    a = np.clip(np.asarray(action, dtype=float).reshape(10), ACTION_LOW, ACTION_HIGH)
    return Command(
        base_twist=a[:3], arm_twist=a[3:9], arm_frame=TwistFrame.CAMERA, gripper_closure=float(a[9])
    )


def flat_observation(obs: Observation, camera: str) -> dict[str, np.ndarray]:
    """The dict observation both adapters share."""
    T = obs.T_odom_base
    return {
        "image": obs.frames[camera].image,
        "arm_q": obs.arm_q.astype(np.float64),
        "arm_qd": obs.arm_qd.astype(np.float64),
        "gripper_opening": np.array([obs.gripper_opening]),
        "base_pose": np.array([T[0, 3], T[1, 3], np.arctan2(T[1, 0], T[0, 0])]),
    }


class ServoDmEnv(dm_env.Environment):
    """dm_env interface: episodes of ``time_limit`` seconds, seeds drawn from ``seed``."""

    def __init__(
        self, config: SceneConfig | None = None, seed: int = 0, time_limit: float = 30.0
    ) -> None:
        self.sim = Simulation(config)
        self.camera = self.sim.observe_cameras[0]
        self.time_limit = float(time_limit)
        self._seeds = np.random.default_rng(seed)
        self._reset_next = True

    def reset(self) -> dm_env.TimeStep:
        obs = self.sim.reset(int(self._seeds.integers(2**31)))
        self._reset_next = False
        return dm_env.restart(flat_observation(obs, self.camera))

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        obs = flat_observation(self.sim.step(command_from_action(action)), self.camera)
        if self.sim.time >= self.time_limit - 1e-9:
            self._reset_next = True
            return dm_env.truncation(0.0, obs)
        return dm_env.transition(0.0, obs)

    def observation_spec(self):
        cam = self.sim.camera_model(self.camera)
        return {
            "image": specs.BoundedArray((cam.height, cam.width, 3), np.uint8, 0, 255, "image"),
            "arm_q": specs.Array((6,), np.float64, "arm_q"),
            "arm_qd": specs.Array((6,), np.float64, "arm_qd"),
            "gripper_opening": specs.Array((1,), np.float64, "gripper_opening"),
            "base_pose": specs.Array((3,), np.float64, "base_pose"),
        }

    def action_spec(self):
        return specs.BoundedArray((10,), np.float64, ACTION_LOW, ACTION_HIGH, "action")

    def close(self) -> None:
        self.sim.close()
