"""Compose a scene from its config with dm_control.mjcf (no XML string pasting).

``build_scene(config)`` returns a :class:`Scene`: the compiled physics, the
names of the robot's parts, the props' handles, and the camera names. The
scene is the static part; :class:`envs.sim.Simulation` runs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from envs.assets import model_path, prop_catalog
from envs.config import SceneConfig
from envs.robot import RobotNames, build_arm, build_mobile_manipulator
from servo.errors import ModelError

ARENAS = {"living_room": "arenas/living_room.xml", "pedestal": "arenas/pedestal_lab.xml"}


@dataclass(frozen=True)
class PropHandle:
    """A prop in a compiled scene."""

    name: str
    body: str  # full MJCF name of its (free) body
    free_joint: str
    visual_geom: str
    collision_geom: str
    texture: str
    spec: dict  # catalogue entry: shape, size_m, mass_kg, ...

    @property
    def half_height(self) -> float:
        size = self.spec["size_m"]
        return 0.5 * (size[2] if self.spec["shape"] == "box" else size[1])


@dataclass
class Scene:
    config: SceneConfig
    mjcf_model: mjcf.RootElement
    physics: mjcf.Physics
    robot: RobotNames
    props: dict[str, PropHandle]
    cameras: dict[str, str]  # short name (hand, standalone, external) -> MJCF name
    mobile: bool


def load_mjcf(path) -> mjcf.RootElement:
    """Parse an MJCF file, turning parse errors into a ModelError that names it."""
    try:
        return mjcf.from_path(str(path))
    except Exception as exc:  # dm_control raises several types for bad XML
        raise ModelError(f"malformed MJCF '{path}': {exc}") from exc


def load_prop(name: str) -> mjcf.RootElement:
    """The MJCF model of catalogue prop ``name`` with its texture and mesh checked."""
    catalog = prop_catalog()
    if name not in catalog:
        raise ModelError(f"unknown prop '{name}'; valid props: {', '.join(catalog)}")
    spec = catalog[name]
    model_path(spec["texture"])  # raises ModelError naming a missing texture
    return load_mjcf(model_path(spec["mjcf"]))


def _compile(root: mjcf.RootElement) -> mjcf.Physics:
    try:
        return mjcf.Physics.from_mjcf_model(root)
    except Exception as exc:
        raise ModelError(f"scene '{root.model}' does not compile: {exc}") from exc


def build_scene(config: SceneConfig) -> Scene:
    """Compose arena, robot and props; compile. Deterministic for a config."""
    arena = load_mjcf(model_path(ARENAS[config.scene]))
    arena.option.timestep = config.physics_timestep
    arena.option.cone = "elliptic"  # pyramidal cones let grasped objects creep
    arena.option.impratio = 10
    arena.option.noslip_iterations = 5  # removes the creep of soft contacts in grasps
    arena.option.integrator = "implicitfast"
    for light in arena.find_all("light"):
        light.castshadow = bool(config.shadows)
        light.diffuse = (
            np.asarray(light.diffuse if light.diffuse is not None else (0.7, 0.7, 0.7))
            * config.light_scale
        )

    if config.scene == "living_room":
        robot_root, arm = build_mobile_manipulator()
        arena.worldbody.attach(robot_root)
        base_body = robot_root.find("body", "base").full_identifier
        robot = RobotNames.find(arm, robot_root, base_body)
        arena.contact.add(
            "exclude", body1=robot_root.find("body", "base"), body2=arm.find("body", "b_base")
        )
    else:
        arm = build_arm()
        arena.find("site", "arm_mount").attach(arm)
        robot = RobotNames.find(arm, None, "pedestal")
        arena.contact.add(
            "exclude", body1=arena.find("body", "pedestal"), body2=arm.find("body", "b_base")
        )

    table_top_z = float(arena.find("site", "table_top").pos[2])
    props: dict[str, PropHandle] = {}
    for placement in config.props:
        prop_root = load_prop(placement.name)
        frame = arena.worldbody.attach(prop_root)
        joint = frame.add("freejoint", name=f"{placement.name}_free")
        frame.pos = (0.0, 0.0, table_top_z)  # actual pose set at reset
        spec = prop_catalog()[placement.name]
        props[placement.name] = PropHandle(
            name=placement.name,
            body=frame.full_identifier if frame.full_identifier else f"{placement.name}/",
            free_joint=joint.full_identifier,
            visual_geom=prop_root.find("geom", "visual").full_identifier,
            collision_geom=prop_root.find("geom", "collision").full_identifier,
            texture=prop_root.find("texture", placement.name).full_identifier,
            spec=spec,
        )
    physics = _compile(arena)
    cameras = {"hand": robot.hand_camera, "standalone": "standalone", "external": "external"}
    return Scene(
        config, arena, physics, robot, props, cameras, mobile=config.scene == "living_room"
    )
