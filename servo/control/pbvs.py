"""Position-based visual servoing, [004 §5.4.1], [004 eqs. 30–37].

Frames (the paper's notation in brackets): ``base`` [R, robot], ``ee``
[G, gripper], ``cam`` [C], ``obj`` [O]. The model tracker estimates T_cam_obj
[C X_O]; the camera-to-robot transform T_base_cam [R X_C] is known (hand-eye
calibration with forward kinematics for an eye-in-hand camera, offline
calibration for a stand-alone one); the desired gripper pose relative to the
object is T_obj_ee* [O X_G*]. Then the desired end-effector pose is

    T_base_ee* = T_base_cam @ T_cam_obj @ T_obj_ee*                     (31, 32, 34)

and the error is the difference between current and desired pose, in
translation and in rotation (theta u), both in the base frame (30, 35)

    e = (t_base_ee - t_base_ee*,  theta u of R_base_ee R_base_ee*^T)    (36)

driven to zero by the proportional law (37) twist = -K e, saturated so its
direction is kept. The end-effector origin moves on a straight line in the
base frame: the behaviour that distinguishes PBVS from IBVS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.control.law import saturate_twist
from servo.errors import ConfigError
from servo.geometry.se3 import so3_log


@dataclass(frozen=True)
class PbvsGains:
    """Proportional gain K [1/s] and velocity limits [m/s], [rad/s]."""

    gain: float = 1.2
    max_linear: float = 0.12
    max_angular: float = 0.6

    def __post_init__(self) -> None:
        if not (self.gain > 0 and self.max_linear > 0 and self.max_angular > 0):
            raise ConfigError(f"PbvsGains must be positive, got {self}")


def desired_ee_pose(
    T_base_cam: np.ndarray, T_cam_obj: np.ndarray, T_obj_ee_desired: np.ndarray
) -> np.ndarray:
    """T_base_ee* (4, 4), [004 eq. 31]."""
    return T_base_cam @ T_cam_obj @ T_obj_ee_desired


def pbvs_error(T_base_ee: np.ndarray, T_base_ee_desired: np.ndarray) -> np.ndarray:
    """e (6,) = (translation [m], theta u [rad]) in the base frame, [004 eqs. 30, 35]."""
    e_t = T_base_ee[:3, 3] - T_base_ee_desired[:3, 3]
    e_r = so3_log(T_base_ee[:3, :3] @ T_base_ee_desired[:3, :3].T)
    return np.concatenate([e_t, e_r])


def pbvs_twist(
    T_base_ee: np.ndarray,
    T_base_ee_desired: np.ndarray,
    gains: PbvsGains = PbvsGains(),
    feed_forward: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The end-effector twist (6,) that drives e to zero, and e.

    feed_forward: (6,) velocity (v [m/s], w [rad/s]) of the desired pose in the
    base frame, added to the proportional term (a moving target: without it
    the law lags by about v / K).

    Returns (twist_ee, e): twist_ee = (v, w) of the end effector relative to the
    base, expressed in the end-effector frame (what the Cartesian velocity
    interface takes); e as :func:`pbvs_error`.
    """
    e = pbvs_error(T_base_ee, T_base_ee_desired)
    twist_base = -gains.gain * e  # (37)
    if feed_forward is not None:
        twist_base = twist_base + np.asarray(feed_forward, dtype=float)
    twist_base = saturate_twist(twist_base, gains.max_linear, gains.max_angular)
    R = T_base_ee[:3, :3]
    return np.concatenate([R.T @ twist_base[:3], R.T @ twist_base[3:]]), e
