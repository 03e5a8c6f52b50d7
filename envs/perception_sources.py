"""An episode's Perception from its spec: each module from its source.

``oracle`` modules read the simulation's ground truth (envs.oracles), seeded per
episode; ``vision`` ones are servo.perception's tuned implementations, with their
trained models from envs.training's cache and, for the human tracker, the room
cameras' calibration and the empty room's depth; a factory reference is your own
module (servo.perception.plugin_module).
"""

from __future__ import annotations

import functools

import numpy as np

from envs import oracles
from envs.sim import Simulation
from servo.perception import ModelLoaders, Perception, plugin_module, vision_module

# Every episode's oracles draw from one generator per module, spawned from the episode
# seed and a salt, in this order (so adding a module leaves the others' draws alone).
ORACLE_ORDER = (
    "detector", "tracker", "pose_init", "model_tracker", "slip_monitor", "window_refiner",
)  # fmt: skip


@functools.cache
def _recognition_templates() -> dict:
    from envs.training import load_or_train_recognition

    return load_or_train_recognition(log=lambda message: None)


def _recognition_template(label: str):
    return _recognition_templates()[label]


def _quiet_eigenspace(label: str):
    from envs.training import load_or_train_eigenspace

    # the grid that holds the close, steep views the mission initialises from
    return load_or_train_eigenspace(label, "mission", log=lambda message: None)


# The trained models of the vision modules, from envs.training's cache (trained on
# first use; `servo train` or envs.training.prepare_vision trains them ahead).
LOADERS = ModelLoaders(recognition=_recognition_template, eigenspace=_quiet_eigenspace)


def oracle_module(module: str, sim: Simulation, rng, target: str, camera: str):
    """The ground-truth ``module`` looking through ``camera`` (its noise from ``rng``)."""
    if module == "slip_monitor":
        return oracles.OracleSlipMonitor(sim, target, rng=rng)
    if module == "human_tracker":
        return oracles.OracleHumanTracker(sim, rng=rng)
    classes = {
        "detector": oracles.OracleDetector,
        "window_refiner": oracles.OracleWindowRefiner,
        "tracker": oracles.OracleTracker2D,
        "pose_init": oracles.OraclePoseInitializer,
        "model_tracker": oracles.OracleModelTracker,
    }
    return classes[module](sim, camera, rng=rng)


def vision_human_tracker(sim: Simulation, seed: int):
    """[002]'s constrained tracker on the four room cameras as RGB-D sensors
    (servo.human.constrained.room_tracker.RoomBodyTracker), against the empty room's
    depth (envs.room_depth), the robot's own links boxed out by its kinematics; depth
    rendering is switched on for those cameras."""
    from envs.capture import humanoid_body_model
    from envs.person import ROOM_CAMERAS, humanoid_model
    from servo.human.common.depth import DepthBackground
    from servo.human.constrained.room_tracker import RoomBodyTracker

    cameras = tuple(ROOM_CAMERAS)
    sim.enable_depth(cameras, seed)
    backgrounds = {n: DepthBackground(sim.room_depth.empty_room(n)) for n in cameras}
    km = humanoid_model()
    return RoomBodyTracker(humanoid_body_model(km), km.qpos0, backgrounds, seed=seed)


def module_from(
    module: str,
    source: str,
    sim: Simulation,
    rng,
    target: str,
    camera: str = "hand",
    setting: str = "fetch",
    seed: int = 0,
):
    """One perception module from its source: the oracle (seeded by ``rng``), the
    project's vision implementation with the task's ``setting``, or a plug-in."""
    if source == "oracle":
        return oracle_module(module, sim, rng, target, camera)
    if source == "vision":
        if module == "human_tracker":
            return vision_human_tracker(sim, seed)
        return vision_module(module, LOADERS, setting)
    return plugin_module(module, source)


def build_perception(
    sim: Simulation,
    spec: dict[str, str],
    seed: int,
    target: str,
    camera: str = "hand",
    setting: str = "fetch",
    salt: int = 0x0AC1E,
) -> Perception:
    """The perception of an episode: every module ``spec`` names (module -> source),
    the oracles seeded from (``seed``, ``salt``) and looking through ``camera``."""
    rngs = dict(zip(ORACLE_ORDER, np.random.default_rng([seed, salt]).spawn(6), strict=True))
    rngs["human_tracker"] = np.random.default_rng([seed, 0x4B])
    return Perception(
        **{
            module: module_from(module, source, sim, rngs[module], target, camera, setting, seed)
            for module, source in spec.items()
        }
    )
