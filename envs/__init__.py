"""The simulation side of the testbed: scenes, robot interface, ground truth, CLI.

Importing ``envs`` first picks a headless OpenGL backend (EGL, else OSMesa)
when none is set and there is no display.
"""

from envs import _gl  # noqa: F401  (must run before mujoco is imported)
from envs.config import PropPlacement, Randomization, SceneConfig
from envs.sim import Simulation

__all__ = ["PropPlacement", "Randomization", "SceneConfig", "Simulation"]
