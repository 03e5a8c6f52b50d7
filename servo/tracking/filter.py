"""Steady-state alpha-beta filter on a piecewise-constant white-acceleration model.

[004 §4], [004 eqs. 1–3]: state x = [x, y, x', y'] (image position [px] and
velocity [px/frame]), x_{k+1} = F x_k + G v_k with acceleration noise v_k of
standard deviation ``sigma_a`` [px/frame^2] constant over a frame, and
measurements z_k = H x_k + w_k of standard deviation ``sigma_z`` [px]. The
Kalman gain of this model converges to K = [alpha, beta/T]: the alpha-beta
filter, with alpha and beta from the tracking index lambda = sigma_a T^2 / sigma_z
(Kalata 1984).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError


def steady_state_gains(sigma_a: float, sigma_z: float, T: float = 1.0) -> tuple[float, float]:
    """(alpha, beta) of the steady-state Kalman filter of the white-acceleration model."""
    if sigma_a <= 0 or sigma_z <= 0 or T <= 0:
        raise ConfigError(f"alpha-beta noise levels must be > 0, got {sigma_a}, {sigma_z}, {T}")
    lam = sigma_a * T**2 / sigma_z
    r = math.sqrt(lam**2 + 8 * lam)
    beta = (lam**2 + 4 * lam - lam * r) / 4
    alpha = -(lam**2 + 8 * lam - (lam + 4) * r) / 8
    return alpha, beta


@dataclass
class AlphaBetaFilter:
    """Predict-update in image coordinates (per frame, T = 1).

    Attributes:
        alpha, beta: steady-state gains; position (2,) [px]; velocity (2,) [px/frame].
    """

    alpha: float
    beta: float
    position: np.ndarray
    velocity: np.ndarray

    @classmethod
    def from_noise(cls, position, sigma_a: float = 1.0, sigma_z: float = 2.0) -> AlphaBetaFilter:
        alpha, beta = steady_state_gains(sigma_a, sigma_z)
        return cls(alpha, beta, np.asarray(position, float).copy(), np.zeros(2))

    def predict(self) -> np.ndarray:
        """x_{k|k-1} = F x_{k-1|k-1}: the predicted position (2,)."""
        self.position = self.position + self.velocity
        return self.position.copy()

    def update(self, z: np.ndarray) -> np.ndarray:
        """Correct with a measurement z (2,) [px]; returns the filtered position."""
        residual = np.asarray(z, float) - self.position
        self.position = self.position + self.alpha * residual
        self.velocity = self.velocity + self.beta * residual
        return self.position.copy()

    def reset(self, position, velocity=None) -> None:
        self.position = np.asarray(position, float).copy()
        self.velocity = np.zeros(2) if velocity is None else np.asarray(velocity, float).copy()
