"""Pose from normal distances: robust Gauss-Newton in se(3) (Drummond-Cipolla) [004 §5.3].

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
out.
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
    n = len(residuals)
    if n == 0:
        return floor
    a = np.abs(residuals)
    k = n // 2
    if n % 2:
        median = float(np.partition(a, k)[k])
    else:  # the mean of the two middle values, as np.median
        part = np.partition(a, (k - 1, k))
        median = 0.5 * float(part[k - 1] + part[k])
    return max(MAD_TO_SIGMA * median, floor)


class _NormalDistances:
    """The normal distances r_i = n_i . (pi(R X_i + t) - e_i) [px] of fixed nodes and their
    Jacobian w.r.t. a camera-frame twist, evaluated at any pose (the loop of fit_pose).

    Per node the constant parts are kept as contiguous rows: the model points
    X (3, N), n_u fx and n_v fy, and k = n . (c - e) with c the principal point.
    """

    def __init__(self, camera: CameraModel, points_obj, normals, edge_points) -> None:
        self.X = np.ascontiguousarray(np.asarray(points_obj, dtype=float).T)  # (3, N)
        self.a = normals[:, 0] * camera.fx
        self.b = normals[:, 1] * camera.fy
        self.k = normals[:, 0] * (camera.cx - edge_points[:, 0]) + normals[:, 1] * (
            camera.cy - edge_points[:, 1]
        )

    def at(self, R: np.ndarray, t: np.ndarray, jacobian: bool = True):
        """(r (N,) [px], J^T (6, N) [px/m, px/rad] or None) at the pose (R, t)."""
        x, y, z = R @ self.X + t[:, None]
        inv_z = 1.0 / z
        image = (self.a * x + self.b * y) * inv_z  # n . (pi(P) - c)
        r = image + self.k
        if not jacobian:
            return r, None
        Jt = np.empty((6, len(z)))
        # n^T dpi/dP: (a / z, b / z, -(a x + b y) / z^2) with a = n_u fx, b = n_v fy
        ja = Jt[0] = self.a * inv_z
        jb = Jt[1] = self.b * inv_z
        jc = Jt[2] = -image * inv_z
        # dP/dxi = [I | -[P]x]:  d . ([P]x^T) = P x d  ->  the rotation part is P x dP
        Jt[3] = y * jc - z * jb
        Jt[4] = z * ja - x * jc
        Jt[5] = x * jb - y * ja
        return r, Jt


def normal_distance_jacobian(
    camera: CameraModel, points_cam: np.ndarray, normals: np.ndarray
) -> np.ndarray:
    """(N, 6) derivative of n_i . pi(P_i) w.r.t. a camera-frame twist (v, w) [px/m, px/rad].

    Args:
        points_cam: (N, 3) [m] model points in the camera frame (z > 0).
        normals: (N, 2) unit image normals.
    """
    nodes = _NormalDistances(camera, points_cam, normals, np.zeros((len(points_cam), 2)))
    return nodes.at(np.eye(3), np.zeros(3))[1].T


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
    """Camera-frame points (N, 3) [m] and normal distances (N,) [px] at the pose T."""
    r, _ = _NormalDistances(camera, points_obj, normals, edge_points).at(
        T[:3, :3], T[:3, 3], jacobian=False
    )
    return points_obj @ T[:3, :3].T + T[:3, 3], r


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
    free_axis: bool = False,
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
            pins unobservable directions (a cylinder's spin about its axis,
            unless free_axis takes it out).
        tolerance: stop when the twist is below this [m, rad].
        prior: (N,) fixed weights multiplying the robust ones (default 1).
        free_axis: the model is symmetric about its z axis (a can, a cup): its
            spin about it is a gauge freedom, and every step and the covariance
            are taken in the five directions of twist orthogonal to the spin's
            (the spin's twist is the covariance's null space). Left in, the spin is
            not exactly unobservable on a finite set of nodes: its least
            eigenvalue of J^T W J lies a few degrees off the spin's twist, so a
            step along it turns the can a fraction of a radian and moves it in
            depth by centimetres.
    """
    T = np.array(T_cam_obj, dtype=float)
    n = len(points_obj)
    prior = np.ones(n) if prior is None else np.asarray(prior, dtype=float)
    weights = np.ones(n)
    scale = scale_floor
    nodes = _NormalDistances(camera, points_obj, normals, edge_points)
    r, Jt = nodes.at(T[:3, :3], T[:3, 3])
    iterations = 0
    B = _gauge_free_basis(T) if free_axis else np.eye(6)  # (6, 5) or (6, 6)
    eye = np.eye(B.shape[1])
    JtWJ = np.eye(6)
    while iterations < max_iterations:
        iterations += 1
        if robust:  # from the first step: the residuals at the initial pose set the scale
            scale = robust_scale(r, scale_floor)
            weights = tukey_weights(r, scale)
        JtW = Jt * (weights * prior)
        JtWJ = JtW @ Jt.T
        A = B.T @ JtWJ @ B
        lam = damping * max(np.trace(A) / len(eye), 1e-12)
        xi = -B @ np.linalg.solve(A + lam * eye, B.T @ (JtW @ r))
        T = se3_exp(xi) @ T
        if free_axis:
            B = _gauge_free_basis(T)
        r, Jt = nodes.at(T[:3, :3], T[:3, 3])
        if float(xi @ xi) < tolerance**2:
            break
    if robust:
        scale = robust_scale(r, scale_floor)
        weights = tukey_weights(r, scale)
    dof = max(float(np.sum(weights > 0)) - B.shape[1], 1.0)  # minus the pose's parameters
    sigma2 = float(np.sum(weights * prior * r**2)) / dof
    covariance = sigma2 * B @ np.linalg.pinv(B.T @ JtWJ @ B) @ B.T
    return PoseFit(T, r, weights, scale, covariance, iterations)


def spin_twist(T_cam_obj: np.ndarray) -> np.ndarray:
    """(6,) unit left twist (v, w) [m, rad] of a turn about the object's z axis through
    its origin at the pose T_cam_obj (4, 4): w = a, v = t x a."""
    a, t = T_cam_obj[:3, 2], T_cam_obj[:3, 3]
    xi = np.concatenate([np.cross(t, a), a])
    return xi / np.linalg.norm(xi)


def _gauge_free_basis(T_cam_obj: np.ndarray) -> np.ndarray:
    """(6, 5) orthonormal basis of the twists orthogonal to the spin's (spin_twist)."""
    return np.linalg.svd(spin_twist(T_cam_obj)[None], full_matrices=True)[2][1:].T
