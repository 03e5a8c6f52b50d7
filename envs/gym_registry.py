"""The testbed's Gymnasium ids, registered when ``envs`` is imported.

``import envs`` then ``gymnasium.make("servo/Fetch-v0")``, or in one call
``gymnasium.make("envs:servo/Fetch-v0")`` (Gymnasium imports ``envs`` first). The
environments themselves are in :mod:`envs.gym_env`, imported on ``make``.
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {
    "servo/Scene-v0": "envs.gym_env:SceneEnv",
    "servo/Fetch-v0": "envs.gym_env:FetchEnv",
    "servo/AlignTrack-v0": "envs.gym_env:AlignTrackEnv",
    "servo/Slip-v0": "envs.gym_env:SlipEnv",
}


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)
