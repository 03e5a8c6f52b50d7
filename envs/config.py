"""Frozen, validated scene configuration.

An invalid value raises ``ConfigError`` naming the field, the value and what
is valid (docs/design.md). Units: metres, radians, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from envs.assets import prop_catalog
from envs.conditions import Conditions
from servo.errors import ConfigError

SCENES = ("living_room", "pedestal")
TABLE_HALF_X_M = 0.40  # half-extent of the dinner table top along world x
TABLE_HALF_Y_M = 0.60


def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return v


def _in_range(name: str, value: float, lo: float, hi: float) -> float:
    v = _finite(name, value)
    if not lo <= v <= hi:
        raise ConfigError(f"{name} must be in [{lo}, {hi}], got {value!r}")
    return v


def prop_names() -> tuple[str, ...]:
    return tuple(prop_catalog())


def footprint_radius(name: str) -> float:
    """Radius [m] of the circle that bounds a prop's footprint on the table."""
    spec = prop_catalog()[name]
    if spec["shape"] == "box":
        w, d, _ = spec["size_m"]
        return 0.5 * math.hypot(w, d)
    return spec["size_m"][0]


def footprints_clear(positions: dict[str, tuple[float, float]], clearance) -> bool:
    """True when no two props' footprint circles come closer than clearance(a, b) [m].

    positions: prop name -> (x, y) [m] on the table.
    """
    names = list(positions)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            (xa, ya), (xb, yb) = positions[a], positions[b]
            if math.hypot(xa - xb, ya - yb) < (
                footprint_radius(a) + footprint_radius(b) + clearance(a, b)
            ):
                return False
    return True


@dataclass(frozen=True)
class PropPlacement:
    """A prop standing upright on the table.

    Attributes:
        name: a prop of the catalogue (``servo scenes`` lists them).
        x, y: position of its centre in the table-top frame [m] (x along world
            x, towards the far side; the robot approaches from -x).
        yaw: rotation about the vertical [rad].
    """

    name: str
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        names = prop_names()
        if self.name not in names:
            raise ConfigError(
                f"PropPlacement.name: unknown prop '{self.name}'; valid props: {', '.join(names)}"
            )
        r = footprint_radius(self.name)
        object.__setattr__(
            self,
            "x",
            _in_range(
                f"PropPlacement({self.name}).x", self.x, -TABLE_HALF_X_M + r, TABLE_HALF_X_M - r
            ),
        )
        object.__setattr__(
            self,
            "y",
            _in_range(
                f"PropPlacement({self.name}).y", self.y, -TABLE_HALF_Y_M + r, TABLE_HALF_Y_M - r
            ),
        )
        object.__setattr__(self, "yaw", _finite(f"PropPlacement({self.name}).yaw", self.yaw))


# Boxes turned (yaw about -90 deg) so that their printed front faces the robot,
# which approaches from -x.
DEFAULT_PROPS = (
    PropPlacement("rice_package", -0.18, 0.02, -1.5708),
    PropPlacement("raisin_box", -0.16, 0.30, -1.2708),
    PropPlacement("soda_can", -0.20, -0.22, 0.0),
    PropPlacement("cup", 0.05, -0.38, 0.0),
    PropPlacement("cleaner_bottle", 0.12, 0.12, -1.9708),
    PropPlacement("soup_can", 0.08, -0.12, 0.0),
    PropPlacement("fruit_can", 0.20, 0.40, 0.0),
    PropPlacement("pasta_box", 0.25, -0.10, -1.0708),
)


# The valid range of each Randomization field.
RANDOMIZATION_RANGES = {
    "prop_xy": (0.0, 0.3),
    "prop_yaw": (0.0, math.pi),
    "light": (0.0, 0.9),
    "texture_hue": (0.0, 180.0),
    "camera_noise": (0.0, 50.0),
}


@dataclass(frozen=True)
class Randomization:
    """What a reset(seed) randomises, and by how much (0 disables each).

    Attributes:
        prop_xy: uniform jitter of each prop's table position, +/- [m].
        prop_yaw: uniform jitter of each prop's yaw, +/- [rad].
        light: relative jitter of light intensities, +/- (0.3 = +/-30 %).
        texture_hue: uniform shift of each prop's texture hue, +/- [deg].
        camera_noise: standard deviation of Gaussian pixel noise [intensity, 0-255].
    """

    prop_xy: float = 0.0
    prop_yaw: float = 0.0
    light: float = 0.0
    texture_hue: float = 0.0
    camera_noise: float = 0.0

    def __post_init__(self) -> None:
        for name, (lo, hi) in RANDOMIZATION_RANGES.items():
            _in_range(f"Randomization.{name}", getattr(self, name), lo, hi)


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines a scene; with a seed, everything about an episode.

    Attributes:
        scene: ``living_room`` (mobile manipulator, eye-in-hand) or ``pedestal``
            (the arm on a fixed pedestal, stand-alone camera, eye-to-hand).
        props: placements on the table; None uses the scene's default set.
        camera_width, camera_height: hand and stand-alone camera images [px].
        external_width, external_height: external view [px].
        shadows: let the lights cast shadows (about 8x slower CPU rendering).
        light_scale: multiplies every light's diffuse intensity.
        robot_start: (x, y, yaw) of the mobile base in the world [m, m, rad].
        randomization: what reset(seed) randomises.
        conditions: the appearance conditions (envs.conditions; drawn per reset from the
            seed, on a random stream of their own).
        control_period: one step(command) [s]; physics_timestep: [s].
        person: where the living room's person stands and how they move
            (envs.person.PersonPlacement), with the room cameras that watch them;
            None: no person.
    """

    scene: str = "living_room"
    props: tuple[PropPlacement, ...] | None = None
    camera_width: int = 320
    camera_height: int = 240
    external_width: int = 480
    external_height: int = 360
    shadows: bool = False
    light_scale: float = 1.0
    robot_start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    randomization: Randomization = field(default_factory=Randomization)
    conditions: Conditions = field(default_factory=Conditions)
    control_period: float = 0.04
    physics_timestep: float = 0.002
    person: object | None = None

    def __post_init__(self) -> None:
        if self.scene not in SCENES:
            raise ConfigError(
                f"SceneConfig.scene: unknown scene '{self.scene}'; valid scenes: "
                f"{', '.join(SCENES)}"
            )
        props = DEFAULT_PROPS if self.props is None else tuple(self.props)
        for p in props:
            if not isinstance(p, PropPlacement):
                raise ConfigError(f"SceneConfig.props must hold PropPlacement, got {p!r}")
        names = [p.name for p in props]
        if len(set(names)) != len(names):
            raise ConfigError(f"SceneConfig.props: each prop may appear once, got {names}")
        object.__setattr__(self, "props", props)
        for name in ("camera_width", "external_width"):
            _in_range(f"SceneConfig.{name}", getattr(self, name), 16, 1280)
        for name in ("camera_height", "external_height"):
            _in_range(f"SceneConfig.{name}", getattr(self, name), 16, 960)
        _in_range("SceneConfig.light_scale", self.light_scale, 0.0, 5.0)
        if len(self.robot_start) != 3:
            raise ConfigError(
                f"SceneConfig.robot_start must be (x, y, yaw), got {self.robot_start!r}"
            )
        object.__setattr__(
            self,
            "robot_start",
            tuple(
                _finite(f"SceneConfig.robot_start[{i}]", v) for i, v in enumerate(self.robot_start)
            ),
        )
        _in_range("SceneConfig.physics_timestep", self.physics_timestep, 1e-4, 0.01)
        _in_range("SceneConfig.control_period", self.control_period, self.physics_timestep, 0.5)
        ratio = self.control_period / self.physics_timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                f"SceneConfig.control_period ({self.control_period}) must be a whole multiple "
                f"of physics_timestep ({self.physics_timestep})"
            )
        if self.person is not None:
            from envs.person import PersonPlacement

            if not isinstance(self.person, PersonPlacement) or self.scene != "living_room":
                raise ConfigError(
                    "SceneConfig.person must be a PersonPlacement, in the living room; got "
                    f"{self.person!r} in '{self.scene}'"
                )
        if not isinstance(self.randomization, Randomization):
            raise ConfigError(
                f"SceneConfig.randomization must be a Randomization, got {self.randomization!r}"
            )

    @property
    def n_substeps(self) -> int:
        return int(round(self.control_period / self.physics_timestep))
