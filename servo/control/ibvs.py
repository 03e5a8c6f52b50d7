"""Image-based visual servoing on model points, [004 §5.4.2], [004 eqs. 38–39].

The features are image points of the tracked object model (its vertices or
rim points) placed by the model tracker's pose: they exist even where the
object is not visible, so the law runs through the whole motion. With
f the current and f* the desired feature vector (normalised image
coordinates x = X/Z, y = Y/Z), the task is an exponential decrease of the
error, f' = K (f* - f) (38), obtained with the camera twist

    v_cam = -K J^+ (f - f*)                                              (39)

J being the point-feature interaction matrix (image Jacobian) of the
standard form (Espiau, Chaumette and Rives 1992): for a point at depth Z,

    [ -1/Z   0    x/Z   x y      -(1 + x^2)   y ]
    [  0    -1/Z  y/Z   1 + y^2  -x y        -x ]

with the camera twist v_cam = (v, w) of the camera relative to the scene,
expressed in the camera frame. The depths come from the model pose: the
current ones, the desired ones, or the mean of the two interaction matrices
(``IbvsGains.depth``), which behave differently on large motions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.control.law import saturate_twist
from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import transform_points

DEPTH_MODES = ("current", "desired", "mean")


@dataclass(frozen=True)
class IbvsGains:
    """Gain K [1/s], velocity limits [m/s], [rad/s], and which depths the Jacobian uses."""

    gain: float = 1.0
    max_linear: float = 0.12
    max_angular: float = 0.6
    depth: str = "mean"

    def __post_init__(self) -> None:
        if not (self.gain > 0 and self.max_linear > 0 and self.max_angular > 0):
            raise ConfigError(f"IbvsGains must be positive, got {self}")
        if self.depth not in DEPTH_MODES:
            raise ConfigError(
                f"IbvsGains.depth '{self.depth}' unknown; choose one of {', '.join(DEPTH_MODES)}"
            )


def point_interaction_matrix(points: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """J (2N, 6) of N normalised image points (N, 2) at depths (N,) [m].

    Rows 2i and 2i + 1 are x and y of point i; columns the camera twist (v, w).
    """
    p = np.asarray(points, float).reshape(-1, 2)
    z = np.asarray(depths, float).reshape(-1)
    if len(z) != len(p):
        raise ConfigError(f"point_interaction_matrix: {len(p)} points but {len(z)} depths")
    if not np.all(np.isfinite(z)) or np.any(z <= 0):
        raise ConfigError("point_interaction_matrix: depths must be finite and > 0 [m]")
    x, y, inv = p[:, 0], p[:, 1], 1.0 / z
    J = np.zeros((2 * len(p), 6))
    J[0::2] = np.column_stack([-inv, 0 * x, x * inv, x * y, -(1 + x * x), y])
    J[1::2] = np.column_stack([0 * y, -inv, y * inv, 1 + y * y, -x * y, -x])
    return J


def model_features(T_cam_obj: np.ndarray, points_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised image points (N, 2) and depths (N,) [m] of model points (N, 3) [m]."""
    P = transform_points(T_cam_obj, points_obj)
    if np.any(P[:, 2] <= 1e-3):
        raise ConfigError("model_features: a model point is behind the camera")
    return CameraModel.normalised(P)


def ibvs_twist(
    features: np.ndarray,
    depths: np.ndarray,
    desired: np.ndarray,
    desired_depths: np.ndarray,
    gains: IbvsGains = IbvsGains(),
) -> tuple[np.ndarray, np.ndarray]:
    """The camera twist (6,) = (v [m/s], w [rad/s]) in the camera frame, [004 eq. 39], and
    the feature error e = f - f* (2N,) [normalised image units].

    The twist is saturated (direction kept) to the gains' limits.
    """
    f = np.asarray(features, float).reshape(-1, 2)
    f_star = np.asarray(desired, float).reshape(-1, 2)
    if f.shape != f_star.shape or len(f) < 3:
        raise ConfigError(
            f"ibvs_twist: need >= 3 current and desired points of the same count, got "
            f"{len(f)} and {len(f_star)}"
        )
    if gains.depth == "current":
        J = point_interaction_matrix(f, depths)
    elif gains.depth == "desired":
        J = point_interaction_matrix(f_star, desired_depths)
    else:
        J = 0.5 * (
            point_interaction_matrix(f, depths) + point_interaction_matrix(f_star, desired_depths)
        )
    e = (f - f_star).reshape(-1)
    twist = -gains.gain * np.linalg.pinv(J) @ e
    return saturate_twist(twist, gains.max_linear, gains.max_angular), e
