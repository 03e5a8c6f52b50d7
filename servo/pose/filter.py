"""12-state pose filter with piecewise-constant white acceleration [004 §5.1] [004 eqs. 26–29].

State x = (X, Y, Z, roll, pitch, yaw, and their rates) [004 eq. 26], motion

    x_{k+1} = F x_k + G v_k,   z_k = H x_k + w_k                          [004 eq. 27]

with F = [[I, dT I], [0, I]], G = [dT^2/2 I; dT I], H = [I | 0] [004 eq. 28]: the
measurement is the pose itself, not image features, so H stays 6 x 12
whatever the number of matched edges [004 eq. 29]. Prediction and update are
filterpy's Kalman filter.

Angles: roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) are taken relative
to an anchor rotation that moves to the estimate after every update, so the
angles stay near zero, far from the Euler singularity at pitch = ±90° and
from wrap-around (the rates become body rates at zero angles).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.geometry.se3 import hat


def rotation_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """R (3, 3) = Rz(yaw) Ry(pitch) Rx(roll) of rpy (3,) [rad] (extrinsic x, y, z)."""
    return Rotation.from_euler("xyz", np.asarray(rpy, dtype=float)).as_matrix()


def rpy_from_rotation(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) (3,) [rad] with rotation_from_rpy(rpy) == R (|pitch| < pi/2)."""
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_euler("xyz")


def body_rates(rpy: np.ndarray, rpy_rates: np.ndarray) -> np.ndarray:
    """Body angular velocity (3,) [rad/s] of roll/pitch/yaw rates at angles rpy."""
    r, p, _ = rpy
    dr, dp, dy = rpy_rates
    return np.array(
        [
            dr - math.sin(p) * dy,
            math.cos(r) * dp + math.sin(r) * math.cos(p) * dy,
            -math.sin(r) * dp + math.cos(r) * math.cos(p) * dy,
        ]
    )


@dataclass(frozen=True)
class PoseFilterConfig:
    """Noise levels of the pose filter.

    Attributes:
        acceleration_m_s2: std of the white acceleration, translation [m/s^2].
        angular_acceleration_rad_s2: std of the angular acceleration [rad/s^2].
        position_noise_m: measurement std of the position [m].
        angle_noise_rad: measurement std of each angle [rad].
        initial_speed_m_s, initial_rate_rad_s: prior std of the velocities.
        velocity_time_constant_s: inf is the paper's constant-velocity model
            [004 eq. 28]; a finite tau lets the velocity decay as exp(-t / tau),
            for objects that mostly rest: where the image cannot tell a
            motion (edges all parallel), a velocity estimate would otherwise
            carry the pose away for ever.
    """

    acceleration_m_s2: float = 2.0
    angular_acceleration_rad_s2: float = 10.0
    position_noise_m: float = 1e-3
    angle_noise_rad: float = math.radians(0.3)
    initial_speed_m_s: float = 0.3
    initial_rate_rad_s: float = 1.0
    velocity_time_constant_s: float = math.inf

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            finite = math.isfinite(value) or name == "velocity_time_constant_s"
            if not (value > 0 and finite):
                raise ConfigError(f"PoseFilterConfig.{name} must be > 0, got {value}")


class PoseFilter:
    """Kalman filter on a 6-DOF pose T_ref_obj and its velocity [004 eqs. 26–29]."""

    def __init__(self, config: PoseFilterConfig | None = None) -> None:
        self.config = config or PoseFilterConfig()
        self._kf = KalmanFilter(dim_x=12, dim_z=6)
        self._kf.H = np.hstack([np.eye(6), np.zeros((6, 6))])  # [004 eq. 28]
        c = self.config
        self._R_nominal = np.diag([c.position_noise_m**2] * 3 + [c.angle_noise_rad**2] * 3)
        self._kf.R = self._R_nominal
        self._R_anchor = np.eye(3)
        self.initialised = False
        self.last_innovation_distance = 0.0

    def reset(self, T_ref_obj: np.ndarray) -> None:
        """Start at pose T_ref_obj (4, 4) with zero velocity."""
        c = self.config
        self._R_anchor = np.array(T_ref_obj[:3, :3], dtype=float)
        self._kf.x = np.zeros((12, 1))  # [004 eq. 26]: (X, Y, Z, roll, pitch, yaw, rates)
        self._kf.x[:3, 0] = T_ref_obj[:3, 3]
        self._kf.P = np.diag(
            [c.position_noise_m**2] * 3
            + [c.angle_noise_rad**2] * 3
            + [c.initial_speed_m_s**2] * 3
            + [c.initial_rate_rad_s**2] * 3
        )
        self.initialised = True

    def _pose(self, x: np.ndarray) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self._R_anchor @ rotation_from_rpy(x[3:6, 0])
        T[:3, 3] = x[:3, 0]
        return T

    @property
    def pose(self) -> np.ndarray:
        """Current estimate T_ref_obj (4, 4)."""
        return self._pose(self._kf.x)

    @property
    def velocity(self) -> np.ndarray:
        """(6,): translation velocity [m/s] in ref, roll/pitch/yaw rates [rad/s]."""
        return self._kf.x[6:, 0].copy()

    def predict(self, dt: float) -> np.ndarray:
        """Propagate dt [s] [004 eq. 29] (its first line); returns the predicted T_ref_obj."""
        if not self.initialised:
            raise ConfigError("PoseFilter.predict before reset")
        if not (dt > 0 and math.isfinite(dt)):
            raise ConfigError(f"PoseFilter.predict: dt must be > 0 s, got {dt}")
        c = self.config
        F = np.eye(12)
        tau = c.velocity_time_constant_s
        if math.isinf(tau):  # [004 eq. 28]
            F[:6, 6:] = dt * np.eye(6)
        else:  # velocity decaying to rest (first-order Gauss-Markov)
            decay = math.exp(-dt / tau)
            F[:6, 6:] = tau * (1.0 - decay) * np.eye(6)
            F[6:, 6:] = decay * np.eye(6)
        g = np.array([0.5 * dt**2, dt])  # G of [004 eq. 28]
        q_block = np.outer(g, g)
        Q = np.zeros((12, 12))
        for axis in range(6):
            sigma = c.acceleration_m_s2 if axis < 3 else c.angular_acceleration_rad_s2
            idx = [axis, axis + 6]
            Q[np.ix_(idx, idx)] = q_block * sigma**2
        self._kf.predict(F=F, Q=Q)  # [004 eq. 29]
        return self.pose

    def update(
        self,
        T_ref_obj: np.ndarray,
        twist_covariance: np.ndarray | None = None,
        gate: float | None = None,
        spin_free: bool = False,
    ) -> np.ndarray | None:
        """Correct with a measured pose (4, 4) [004 eq. 29]; returns the estimate T_ref_obj.

        ``twist_covariance`` (6, 6): uncertainty of the measurement as a left
        twist (v [m], w [rad]) in the ref frame (T_meas = exp(xi^) T_true). It
        is added to the configured measurement noise, so directions the image
        hardly constrains (a box seen face-on turning about its axis) follow
        the motion model instead of the measurement. With ``gate``, a
        measurement whose squared Mahalanobis innovation exceeds it is
        rejected (returns None, the state stays predicted); ``spin_free``
        leaves the turn about the object's z axis out of that test (a
        cylinder's spin, which its image does not show).
        """
        T = np.asarray(T_ref_obj, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"PoseFilter.update: pose must be a finite (4, 4), got {T}")
        z = np.concatenate([T[:3, 3], rpy_from_rotation(self._R_anchor.T @ T[:3, :3])])
        R = self._R_nominal
        if twist_covariance is not None:
            # d(t, rpy) = [[I, -[t]x], [0, R^T]] xi  (rpy near zero: body rotation)
            G = np.zeros((6, 6))
            G[:3, :3] = np.eye(3)
            G[:3, 3:] = -hat(T[:3, 3])
            G[3:, 3:] = T[:3, :3].T
            R = R + G @ np.asarray(twist_covariance, dtype=float) @ G.T
        if gate is not None:  # against the nominal noise: a poor fit must not widen its gate
            y = z - (self._kf.H @ self._kf.x)[:, 0]
            S = self._kf.H @ self._kf.P @ self._kf.H.T + self._R_nominal
            if spin_free:  # yaw: the turn about the object's own z axis (angles near zero)
                y, S = y[:5], S[:5, :5]
            self.last_innovation_distance = float(y @ np.linalg.solve(S, y))
            if self.last_innovation_distance > gate:
                return None
        self._kf.update(z.reshape(6, 1), R=R)  # [004 eq. 29]
        self._reanchor()
        return self.pose

    def _reanchor(self) -> None:
        x = self._kf.x
        rpy, rates = x[3:6, 0].copy(), x[9:12, 0].copy()
        self._R_anchor = self._R_anchor @ rotation_from_rpy(rpy)
        x[3:6, 0] = 0.0
        x[9:12, 0] = body_rates(rpy, rates)  # rates at zero angles are body rates
