"""The simulation side of the testbed: scenes, robot interface, ground truth, CLI.

Importing ``envs`` first picks a headless OpenGL backend (EGL, else OSMesa)
when none is set and there is no display, and registers the Gymnasium ids
(``servo/Fetch-v0``, ``servo/AlignTrack-v0``, ``servo/Scene-v0``).
"""

from envs import _gl  # noqa: F401  (must run before mujoco is imported)
from envs.config import PropPlacement, Randomization, SceneConfig
from envs.gym_registry import register_envs
from envs.sim import Simulation

register_envs()  # gymnasium.make("servo/Fetch-v0"), ... (envs.gym_registry)

__all__ = ["PropPlacement", "Randomization", "SceneConfig", "Simulation"]
