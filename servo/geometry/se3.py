"""SE(3) and SO(3): exponential and logarithm maps, adjoint, small helpers.

Conventions (docs/design.md): ``T_a_b`` is the 4x4 pose of frame b in frame a and
maps points from b to a. A twist is ``(v, w)``: linear velocity [m/s] then
angular velocity [rad/s]. ``se3_exp(xi)`` is the displacement reached by
holding the body twist ``xi`` for unit time, so a frame moving with constant
body twist ``xi`` for ``t`` seconds ends at ``T0 @ se3_exp(t * xi)``.
"""

from __future__ import annotations

import math

import numpy as np

_EPS = 1e-9
_I3 = np.eye(3)
_I3.setflags(write=False)


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix (3, 3) of w (3,): ``hat(w) @ p == cross(w, p)``."""
    wx, wy, wz = np.asarray(w, dtype=float)
    return np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])


def so3_exp(w: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of the rotation vector w (3,) [rad] (Rodrigues)."""
    w = np.asarray(w, dtype=float)
    theta = float(np.linalg.norm(w))
    K = hat(w)
    if theta < _EPS:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(theta) / theta * K + (1.0 - np.cos(theta)) / theta**2 * K @ K


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation (3, 3) by ``yaw`` [rad] about z: ``so3_exp((0, 0, yaw))`` in closed form."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_quaternion(yaw: float) -> np.ndarray:
    """Unit quaternion (4,) (w, x, y, z) of the rotation by ``yaw`` [rad] about z."""
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def so3_log(R: np.ndarray) -> np.ndarray:
    """Rotation vector theta*u (3,) [rad] of a rotation matrix R (3, 3), theta in [0, pi]."""
    R = np.asarray(R, dtype=float)
    cos_theta = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = float(np.arccos(cos_theta))
    if theta < 1e-6:
        return 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if np.pi - theta < 1e-4:
        # Near pi: axis from the symmetric part, (R + R^T)/2 ~ 2 u u^T - I.
        B = ((R + R.T) / 2.0 + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(B)))
        u = B[:, i] / np.sqrt(max(B[i, i], _EPS))
        u = u / np.linalg.norm(u)
        # Fix the sign with the antisymmetric part (zero exactly at pi).
        s = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        if s @ u < 0:
            u = -u
        return theta * u
    return (
        theta
        / (2.0 * np.sin(theta))
        * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    )


def so3_log_many(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) [rad], angles in [0, pi], of rotation matrices (..., 3, 3):
    the batched so3_log. The angle is atan2(sin, cos) (accurate near 0 and pi); near pi
    the axis comes from the symmetric part, (R + Rᵀ)/2 − cos θ I = (1 − cos θ) u uᵀ."""
    R = np.asarray(R, dtype=float)
    s = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )  # 2 sin θ u
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    s_norm = np.linalg.norm(s, axis=-1)
    theta = np.arctan2(s_norm / 2.0, cos)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(
            (s_norm > 1e-12)[..., None], s * (theta / s_norm)[..., None], s / 2.0
        )  # θ u; for θ -> 0, θ u -> s / 2
    near_pi = (s_norm < 2e-3) & (cos < 0.0)
    if np.any(near_pi):
        Rp, c = R[near_pi], np.clip(cos[near_pi], -1.0, 1.0)
        B = ((Rp + Rp.transpose(0, 2, 1)) / 2.0 - c[:, None, None] * np.eye(3)) / (1.0 - c)[
            :, None, None
        ]  # u uᵀ
        i = np.argmax(np.diagonal(B, axis1=1, axis2=2), axis=1)
        u = B[np.arange(len(B)), :, i]
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        sign = np.where(np.einsum("ni,ni->n", u, s[near_pi]) < 0.0, -1.0, 1.0)
        out[near_pi] = (sign * theta[near_pi])[:, None] * u
    return out


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(w))
    K = hat(w)
    if theta < _EPS:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return (
        np.eye(3)
        + (1.0 - np.cos(theta)) / theta**2 * K
        + (theta - np.sin(theta)) / theta**3 * K @ K
    )


def se3_exp(xi: np.ndarray) -> np.ndarray:
    """Homogeneous transform (4, 4) of the twist xi = (v [m], w [rad]) (6,).

    R = I + A K + B K^2 (Rodrigues) and t = (I + B K + C K^2) v (the left
    Jacobian), K = hat(w), with A = sin(theta)/theta, B = (1 - cos(theta))/theta^2,
    C = (theta - sin(theta))/theta^3 (their limits 1, 1/2, 1/6 at theta -> 0).
    """
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (6,):
        raise ValueError(f"twist must have shape (6,), got {xi.shape}")
    v = xi[:3]
    wx, wy, wz = float(xi[3]), float(xi[4]), float(xi[5])
    theta = math.sqrt(wx * wx + wy * wy + wz * wz)
    if theta < _EPS:
        A, B, C = 1.0, 0.5, 1.0 / 6.0
    else:
        s, c = math.sin(theta), math.cos(theta)
        A, B, C = s / theta, (1.0 - c) / theta**2, (theta - s) / theta**3
    K = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    K2 = K @ K
    T = np.eye(4)
    T[:3, :3] = A * K + B * K2
    T[:3, :3] += _I3
    T[:3, 3] = v + (B * K + C * K2) @ v
    return T


def se3_log(T: np.ndarray) -> np.ndarray:
    """Twist (6,) = (v, w) with ``se3_exp(se3_log(T)) == T`` (rotation angle < pi)."""
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"transform must have shape (4, 4), got {T.shape}")
    w = so3_log(T[:3, :3])
    v = np.linalg.solve(_left_jacobian(w), T[:3, 3])
    return np.concatenate([v, w])


def adjoint(T_a_b: np.ndarray) -> np.ndarray:
    """Adjoint (6, 6) mapping a twist in frame b to frame a: ``xi_a = Ad @ xi_b``."""
    R, t = T_a_b[:3, :3], T_a_b[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[:3, 3:] = hat(t) @ R
    Ad[3:, 3:] = R
    return Ad


def transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Homogeneous transform (4, 4) from R (3, 3) and t (3,) [m]."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


def invert(T_a_b: np.ndarray) -> np.ndarray:
    """``T_b_a`` from ``T_a_b`` (4, 4), without a general matrix inverse."""
    R, t = T_a_b[:3, :3], T_a_b[:3, 3]
    return transform(R.T, -R.T @ t)


def transform_points(T_a_b: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """Points (N, 3) in frame b -> (N, 3) in frame a [m]."""
    points_b = np.asarray(points_b, dtype=float)
    return points_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def fit_rigid(points_from: np.ndarray, points_to: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rotation R (3, 3) and translation t (3,) minimising Σ ‖R x_i + t − y_i‖² over
    matched points x (M, 3) -> y (M, 3), M >= 3 not collinear (Kabsch, by SVD)."""
    X, Y = np.asarray(points_from, dtype=float), np.asarray(points_to, dtype=float)
    if X.shape != Y.shape or X.ndim != 2 or X.shape[1] != 3 or len(X) < 3:
        raise ValueError(f"fit_rigid: need matched (M >= 3, 3) points, got {X.shape}, {Y.shape}")
    cx, cy = X.mean(axis=0), Y.mean(axis=0)
    U, _, Vt = np.linalg.svd((X - cx).T @ (Y - cy))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])  # no reflection
    R = Vt.T @ D @ U.T
    return R, cy - R @ cx


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """T_world_cam (4, 4) of an OpenCV camera (x right, y down, z forward) at ``eye`` (3,)
    [m] looking at ``target`` (3,) [m], its x axis level in a z-up world (undefined when
    looking straight up or down)."""
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = eye
    return T
