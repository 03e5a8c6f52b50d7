"""Coarse image-based servoing for transport [004 §2], [004 §4].

While the base drives up to the table, the tracked object is kept in view:
the base turns towards it, the hand camera tilts to keep it vertically
centred, and the base approaches until the object, ranged from its apparent
size, is at a stand-off distance. Only the 2-D track, the camera calibration
(K and T_base_cam) and the object's known size are used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import transform_points


@dataclass(frozen=True)
class TransportGains:
    """Gains and limits of the transport servo.

    Attributes:
        standoff: desired horizontal distance from the base centre to the object [m].
        tolerance: |distance - standoff| [m] and |heading| [rad] at which transport is done.
        k_forward [1/s], max_forward [m/s]; k_turn [1/s], max_turn [rad/s];
        k_tilt [1/s]: camera pitch rate per unit of normalised vertical image error.
    """

    standoff: float = 0.72
    tolerance: tuple[float, float] = (0.03, math.radians(3.0))
    k_forward: float = 0.8
    max_forward: float = 0.35
    k_turn: float = 1.5
    max_turn: float = 0.6
    k_tilt: float = 1.5

    def __post_init__(self) -> None:
        if self.standoff <= 0 or min(self.tolerance) <= 0:
            raise ConfigError(f"TransportGains: standoff and tolerance must be > 0, got {self}")


def range_from_size(camera: CameraModel, window_height_px: float, object_height_m: float) -> float:
    """Distance [m] along the optical axis of an object of known height seen h px tall."""
    if window_height_px <= 0:
        raise ValueError(f"window height must be > 0 px, got {window_height_px}")
    return camera.fy * object_height_m / window_height_px


def transport_command(
    camera: CameraModel,
    T_base_cam: np.ndarray,
    position_px: np.ndarray,
    window_height_px: float,
    object_height_m: float,
    gains: TransportGains = TransportGains(),
) -> tuple[np.ndarray, np.ndarray, bool, float]:
    """One step of the transport servo.

    Args:
        camera: hand camera intrinsics; T_base_cam (4, 4): its pose in the base frame.
        position_px (2,): tracked image position of the object [px].
        window_height_px: height of its window of attention [px].
        object_height_m: the object model's height [m].

    Returns:
        (base_twist (3,) (vx, vy, wz), camera_twist (6,), done, distance [m]).
    """
    u, v = np.asarray(position_px, dtype=float)
    depth = range_from_size(camera, window_height_px, object_height_m)
    p_cam = camera.back_project(np.array([[u, v]]), depth)
    p_base = transform_points(T_base_cam, p_cam)[0]
    distance = float(math.hypot(p_base[0], p_base[1]))
    heading = float(math.atan2(p_base[1], p_base[0]))
    wz = float(np.clip(gains.k_turn * heading, -gains.max_turn, gains.max_turn))
    approach = distance - gains.standoff
    vx = gains.k_forward * approach * max(0.0, math.cos(heading)) ** 4
    vx = float(np.clip(vx, -0.1, gains.max_forward))
    # Keep the object vertically centred: rotate the camera about its x axis
    # (negative pitches the optical axis down, towards image +v).
    ey = (v - camera.cy) / camera.fy
    camera_twist = np.zeros(6)
    camera_twist[3] = -gains.k_tilt * ey
    done = abs(approach) < gains.tolerance[0] and abs(heading) < gains.tolerance[1]
    return np.array([vx, 0.0, wz]), camera_twist, done, distance
