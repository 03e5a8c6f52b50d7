"""What a reset draws: the scene's randomisation, from a random state passed in.

:class:`SceneRandomizer` turns a ``numpy.random.Generator`` into a
:class:`SceneDraw` (prop poses on the table, light scales, texture hue shifts,
the seed of the camera noise) by the config's :class:`envs.config.Randomization`;
the simulation applies it. The draws come in a fixed order, so a seed gives
one scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from envs.config import (
    TABLE_HALF_X_M,
    TABLE_HALF_Y_M,
    SceneConfig,
    footprint_radius,
    footprints_clear,
)
from servo.errors import ConfigError

PLACEMENT_ATTEMPTS = 200  # prop layouts drawn before giving up on a non-overlapping one
PROP_CLEARANCE_M = 0.01  # the props' footprints stay this far apart [m]


@dataclass(frozen=True)
class SceneDraw:
    """One reset's random draw.

    Attributes:
        prop_poses: prop name -> (x, y, yaw) [m, m, rad] in the table-top frame.
        light_scale: factor on each light's diffuse intensity, (n_lights,) or a
            scalar 1.0 when lights are not randomised.
        texture_hue_deg: prop name -> hue shift of its texture [deg].
        noise_seed: seed of the camera-noise generator for the episode.
    """

    prop_poses: dict[str, tuple[float, float, float]]
    light_scale: np.ndarray | float
    texture_hue_deg: dict[str, float]
    noise_seed: int


def placement_valid(poses: dict[str, tuple[float, float, float]]) -> bool:
    """Every prop (x, y, yaw) on the table top, PROP_CLEARANCE_M clear of the others."""
    for name, (x, y, _) in poses.items():
        r = footprint_radius(name)
        if abs(x) > TABLE_HALF_X_M - r or abs(y) > TABLE_HALF_Y_M - r:
            return False
    return footprints_clear({n: p[:2] for n, p in poses.items()}, lambda a, b: PROP_CLEARANCE_M)


class SceneRandomizer:
    """Draws a scene's randomisation.

    Args:
        config: the scene (its props, their configured poses and the Randomization).
        n_lights: the compiled scene's light count.
    """

    def __init__(self, config: SceneConfig, n_lights: int) -> None:
        self.config = config
        self.n_lights = int(n_lights)

    def prop_poses(self, rng: np.random.Generator) -> dict[str, tuple[float, float, float]]:
        """Jittered (x, y, yaw) per prop on the table, redrawn until none overlap."""
        rnd = self.config.randomization
        poses: dict[str, tuple[float, float, float]] = {}
        for _attempt in range(PLACEMENT_ATTEMPTS):
            poses.clear()
            for p in self.config.props:
                dx, dy = rng.uniform(-rnd.prop_xy, rnd.prop_xy, 2) if rnd.prop_xy else (0, 0)
                dyaw = rng.uniform(-rnd.prop_yaw, rnd.prop_yaw) if rnd.prop_yaw else 0.0
                poses[p.name] = (p.x + dx, p.y + dy, p.yaw + dyaw)
            if placement_valid(poses):
                return poses
        raise ConfigError(
            "could not place the props without overlap: reduce "
            "Randomization.prop_xy or the number of props"
        )

    def draw(self, rng: np.random.Generator) -> SceneDraw:
        """The reset's draw: prop poses, then light scales, then hue shifts (props in
        config order), then the noise seed."""
        rnd = self.config.randomization
        poses = self.prop_poses(rng)
        light = 1.0 + (rng.uniform(-rnd.light, rnd.light, self.n_lights) if rnd.light else 0.0)
        hue = {
            p.name: rng.uniform(-rnd.texture_hue, rnd.texture_hue) if rnd.texture_hue else 0.0
            for p in self.config.props
        }
        return SceneDraw(poses, light, hue, int(rng.integers(2**63)))


def hue_shifted(rgb: np.ndarray, shift_deg: float) -> np.ndarray:
    """An (H, W, 3) uint8 RGB image with its hue turned by shift_deg [deg] (OpenCV's
    8-bit HSV: hue in 2-degree steps, wrapping at 180)."""
    if shift_deg == 0.0:
        return rgb
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2HSV)
    hsv[..., 0] = (hsv[..., 0].astype(int) + int(round(shift_deg / 2))) % 180
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
