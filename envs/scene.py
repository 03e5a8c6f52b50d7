"""Compose a scene from its config with dm_control.mjcf (no XML string pasting).

``build_scene(config)`` returns a :class:`Scene`: the compiled physics, the
robot and the props (entities that own their MJCF subtrees: envs.robot.Robot,
envs.props.Prop), and the camera names. The scene is the static part;
:class:`envs.sim.Simulation` runs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from envs.assets import load_mjcf, model_path
from envs.config import SceneConfig
from envs.props import Prop, load_prop
from envs.robot import Robot
from servo.errors import ModelError

__all__ = ["ARENAS", "Scene", "build_scene", "load_mjcf", "load_prop"]

ARENAS = {"living_room": "arenas/living_room.xml", "pedestal": "arenas/pedestal_lab.xml"}
NEAR_CLIP_M = 0.01  # the near clipping plane [m]: a held object lies 4.5 cm from the hand camera
FAR_CLIP_M = 50.0  # and their far plane [m], beyond any wall of the arenas


@dataclass
class Scene:
    """A compiled scene: config, the arena's MJCF (robot and props attached), physics,
    the robot and props entities, camera short names (hand, standalone, external) ->
    MJCF names, and whether the robot is the mobile one."""

    config: SceneConfig
    mjcf_model: mjcf.RootElement
    physics: mjcf.Physics
    robot: Robot
    props: dict[str, Prop]
    cameras: dict[str, str]
    mobile: bool
    person: bool = False


def _compile(root: mjcf.RootElement) -> mjcf.Physics:
    try:
        physics = mjcf.Physics.from_mjcf_model(root)
    except Exception as exc:
        raise ModelError(f"scene '{root.model}' does not compile: {exc}") from exc
    # MuJoCo's clipping planes are fractions of the model's extent (13.6 m for the
    # living room): its default near plane, 1 % of it, cut away everything within
    # 13.6 cm of the hand camera, the held object included. Absolute planes instead.
    vis_map, extent = physics.model.vis.map, physics.model.stat.extent
    vis_map.znear, vis_map.zfar = NEAR_CLIP_M / extent, FAR_CLIP_M / extent
    return physics


def build_scene(config: SceneConfig) -> Scene:
    """Compose arena, robot and props; compile. Deterministic for a config."""
    arena = load_mjcf(model_path(ARENAS[config.scene]))
    arena.option.timestep = config.physics_timestep
    arena.option.cone = "elliptic"  # pyramidal cones let grasped objects creep
    arena.option.impratio = 10
    arena.option.noslip_iterations = 5  # removes the creep of soft contacts in grasps
    arena.option.integrator = "implicitfast"
    for light in arena.find_all("light"):
        light.castshadow = bool(config.shadows or config.conditions.shadows)
        light.diffuse = (
            np.asarray(light.diffuse if light.diffuse is not None else (0.7, 0.7, 0.7))
            * config.light_scale
        )
    mobile = config.scene == "living_room"
    robot = Robot(mobile)
    robot.attach(arena)
    table_top_z = float(arena.find("site", "table_top").pos[2])
    props: dict[str, Prop] = {}
    for placement in config.props:
        props[placement.name] = prop = Prop(placement.name)
        prop.attach(arena, table_top_z)
    cameras = {"hand": robot.names.hand_camera, "standalone": "standalone", "external": "external"}
    if config.person is not None:
        from envs.person import add_room_cameras, attach_person

        attach_person(arena, tuple(p.body for p in props.values()))
        cameras.update({name: name for name in add_room_cameras(arena)})
    physics = _compile(arena)
    person = config.person is not None
    return Scene(config, arena, physics, robot, props, cameras, mobile=mobile, person=person)
