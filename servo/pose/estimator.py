"""Pose from normal distances: robust Gauss-Newton in se(3) (Drummond-Cipolla; paper 004 §5.3).

Each matched node i gives a model point X_i (object frame), the image normal
n_i of its edge and the image edge point e_i found along that normal. The
pose T_cam_obj is refined to minimise sum_i w_i (n_i . (pi(T X_i) - e_i))^2,
where pi projects with the camera model, by iterating

    xi = argmin sum_i w_i (J_i xi + r_i)^2,   T <- exp(xi^) T,

with J_i = n_i^T dpi/dP [I | -[P_i]x] the derivative of the normal distance
for a twist xi = (v, w) [m, rad] applied in the camera frame (left
perturbation). The weights w_i come from Tukey's biweight with a scale from
1.4826 x the median absolute residual (iteratively reweighted least
squares, robust from the first step), so occluded and mismatched nodes drop
out. (A first step of plain least squares let a few matches 3-4 px off
carry the pose of a box 28 mm along its thin side, onto its other face's
edges, on a coarse pyramid level at the start.)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import se3_exp

TUKEY_C = 4.6851  # 95 % efficiency on Gaussian residuals
MAD_TO_SIGMA = 1.4826


def tukey_weights(residuals: np.ndarray, scale: float) -> np.ndarray:
    """Tukey biweight weights (N,) in [0, 1] of residuals (N,) with a scale [same unit]."""
    u = residuals / (TUKEY_C * scale)
    return np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)


def robust_scale(residuals: np.ndarray, floor: float) -> float:
    """sigma = 1.4826 * median |r| (residuals are zero-mean at the solution), at least ``floor``."""
    if len(residuals) == 0:
        return floor
    return max(MAD_TO_SIGMA * float(np.median(np.abs(residuals))), floor)


def normal_distance_jacobian(
    camera: CameraModel, points_cam: np.ndarray, normals: np.ndarray
) -> np.ndarray:
    """(N, 6) derivative of n_i . pi(P_i) w.r.t. a camera-frame twist (v, w) [px/m, px/rad].

    Args:
        points_cam: (N, 3) [m] model points in the camera frame (z > 0).
        normals: (N, 2) unit image normals.
    """
    x, y, z = points_cam.T
    inv_z = 1.0 / z
    a = normals[:, 0] * camera.fx
    b = normals[:, 1] * camera.fy
    # n^T dpi/dP: (N, 3)
    dP = np.column_stack([a * inv_z, b * inv_z, -(a * x + b * y) * inv_z**2])
    # dP/dxi = [I | -[P]x]:  d . ([P]x^T) = P x d  ->  the rotation part is P x dP
    rot = np.column_stack(
        [y * dP[:, 2] - z * dP[:, 1], z * dP[:, 0] - x * dP[:, 2], x * dP[:, 1] - y * dP[:, 0]]
    )
    return np.hstack([dP, rot])


class PoseFit(NamedTuple):
    """Result of :func:`fit_pose`.

    Attributes:
        T_cam_obj: (4, 4) refined pose.
        residuals: (N,) [px] final normal distances n . (pi(T X) - e).
        weights: (N,) final robust weights in [0, 1].
        scale: robust residual scale [px].
        covariance: (6, 6) of the twist (v, w) at the solution [m, rad]^2.
        iterations: Gauss-Newton iterations run.
    """

    T_cam_obj: np.ndarray
    residuals: np.ndarray
    weights: np.ndarray
    scale: float
    covariance: np.ndarray
    iterations: int


def _residuals(camera, T, points_obj, normals, edge_points):
    P = points_obj @ T[:3, :3].T + T[:3, 3]
    uv = np.column_stack(
        [camera.fx * P[:, 0] / P[:, 2] + camera.cx, camera.fy * P[:, 1] / P[:, 2] + camera.cy]
    )
    return P, np.einsum("ij,ij->i", normals, uv - edge_points)


def fit_pose(
    camera: CameraModel,
    T_cam_obj: np.ndarray,
    points_obj: np.ndarray,
    normals: np.ndarray,
    edge_points: np.ndarray,
    robust: bool = True,
    max_iterations: int = 10,
    scale_floor: float = 0.5,
    damping: float = 1e-6,
    tolerance: float = 1e-5,
    prior: np.ndarray | None = None,
) -> PoseFit:
    """Refine T_cam_obj so the model points project onto their matched edge lines.

    Args:
        camera: intrinsics.
        T_cam_obj: (4, 4) initial pose.
        points_obj: (N, 3) [m] model points; normals (N, 2) unit image normals;
            edge_points (N, 2) [px] the image edge points found along them.
        robust: Tukey IRLS (False: plain least squares, the baseline).
        scale_floor: least residual scale [px] (noise-free images have MAD ~ 0).
        damping: Levenberg term relative to the mean diagonal of J^T W J; it
            pins unobservable directions (a cylinder's spin about its axis).
        tolerance: stop when the twist is below this [m, rad].
        prior: (N,) fixed weights multiplying the robust ones (default 1).
    """
    T = np.array(T_cam_obj, dtype=float)
    n = len(points_obj)
    prior = np.ones(n) if prior is None else np.asarray(prior, dtype=float)
    weights = np.ones(n)
    scale = scale_floor
    P, r = _residuals(camera, T, points_obj, normals, edge_points)
    iterations = 0
    JtWJ = np.eye(6)
    while iterations < max_iterations:
        iterations += 1
        if robust:  # from the first step: the residuals at the initial pose set the scale
            scale = robust_scale(r, scale_floor)
            weights = tukey_weights(r, scale)
        J = normal_distance_jacobian(camera, P, normals)
        JtW = J.T * (weights * prior)
        JtWJ = JtW @ J
        lam = damping * max(np.trace(JtWJ) / 6.0, 1e-12)
        xi = -np.linalg.solve(JtWJ + lam * np.eye(6), JtW @ r)
        T = se3_exp(xi) @ T
        P, r = _residuals(camera, T, points_obj, normals, edge_points)
        if np.linalg.norm(xi) < tolerance:
            break
    if robust:
        scale = robust_scale(r, scale_floor)
        weights = tukey_weights(r, scale)
    dof = max(float(np.sum(weights > 0)) - 6.0, 1.0)
    sigma2 = float(np.sum(weights * prior * r**2)) / dof
    covariance = sigma2 * np.linalg.pinv(JtWJ)
    return PoseFit(T, r, weights, scale, covariance, iterations)
