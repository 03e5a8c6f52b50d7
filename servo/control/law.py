"""What every servo law shares: convergence criteria and velocity saturation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError


@dataclass(frozen=True)
class Convergence:
    """A pose error has converged when ||t|| < translation [m] and ||theta u|| < rotation [rad].

    Defaults are paper-grade alignment: 1 mm and 0.5 deg.
    """

    translation: float = 1e-3
    rotation: float = np.deg2rad(0.5)

    def __post_init__(self) -> None:
        if not (self.translation > 0 and self.rotation > 0):
            raise ConfigError(f"Convergence thresholds must be > 0, got {self}")

    def reached(self, error: np.ndarray) -> bool:
        """error (6,) = (t [m], theta u [rad])."""
        e = np.asarray(error, dtype=float)
        return bool(
            np.linalg.norm(e[:3]) < self.translation and np.linalg.norm(e[3:]) < self.rotation
        )


def saturate_twist(twist: np.ndarray, max_linear: float, max_angular: float) -> np.ndarray:
    """Scale a twist (6,) uniformly so ||v|| <= max_linear [m/s], ||w|| <= max_angular [rad/s].

    Uniform scaling keeps the direction of motion, so a proportional law
    still decreases its error monotonically while saturated.
    """
    twist = np.asarray(twist, dtype=float)
    scale = 1.0
    nv, nw = np.linalg.norm(twist[:3]), np.linalg.norm(twist[3:])
    if nv > max_linear:
        scale = min(scale, max_linear / nv)
    if nw > max_angular:
        scale = min(scale, max_angular / nw)
    return twist * scale
