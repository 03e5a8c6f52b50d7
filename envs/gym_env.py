"""A Gymnasium wrapper over :class:`envs.sim.Simulation` (passes gymnasium's env checker).

Same action and observation layout as :mod:`envs.dm_env_adapter`.
``render()`` returns the external view (render_mode ``rgb_array``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.config import SceneConfig
from envs.dm_env_adapter import ACTION_HIGH, ACTION_LOW, command_from_action, flat_observation
from envs.sim import Simulation


class ServoGymEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        config: SceneConfig | None = None,
        time_limit: float = 30.0,
        render_mode: str | None = None,
    ) -> None:
        self.sim = Simulation(config)
        self.camera = self.sim.observe_cameras[0]
        self.time_limit = float(time_limit)
        self.render_mode = render_mode
        cam = self.sim.camera_model(self.camera)
        inf = np.inf
        self.observation_space = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (cam.height, cam.width, 3), np.uint8),
                "arm_q": spaces.Box(-inf, inf, (6,), np.float64),
                "arm_qd": spaces.Box(-inf, inf, (6,), np.float64),
                "gripper_opening": spaces.Box(-inf, inf, (1,), np.float64),
                "base_pose": spaces.Box(-inf, inf, (3,), np.float64),
            }
        )
        self.action_space = spaces.Box(
            ACTION_LOW.astype(np.float32), ACTION_HIGH.astype(np.float32), dtype=np.float32
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31))
        obs = self.sim.reset(episode_seed)
        return flat_observation(obs, self.camera), {"seed": episode_seed}

    def step(self, action):
        obs = self.sim.step(command_from_action(action))
        truncated = self.sim.time >= self.time_limit - 1e-9
        return flat_observation(obs, self.camera), 0.0, False, truncated, {}

    def render(self):
        if self.render_mode == "rgb_array":
            return self.sim.render("external")
        return None

    def close(self) -> None:
        self.sim.close()
