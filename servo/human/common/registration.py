"""Closed-form registration, 3-D scene flow and articulation points ([000], [001]).

* :func:`absolute_orientation` — Horn's closed-form absolute orientation with
  unit quaternions ([001 §9], [001 eqs. 6–8] and the appendix's matrix N): the
  rotation is the eigenvector of the largest eigenvalue of the symmetric
  4x4 matrix N built from the sums S_ab = sum_i x1_a x2_b; the translation
  the difference of the centroids. ``about_centroid=False`` gives the
  rotation about the origin of the points' frame (a joint's centre,
  [001 eqs. 9–10]).
* :func:`hinge_angle` — the same for a 1-DOF joint: both point sets are
  projected onto the plane normal to the axis ([001 §9], level 3).
* :func:`scene_flow` — the 3-D displacement of points from their optical
  flow in several calibrated views, by least squares over the views
  ([001 §8]; >= 3 views in the paper, 2 suffice geometrically).
* :func:`articulation_point` — the joint shared by two rigid parts from
  their motions: R_a y + t_a = R_b y + t_b at every frame, stacked and
  solved by SVD least squares ([000 §3.3], [000 eq. 9]); for a hinge, whose
  motions fix the joint only up to its axis, :func:`articulation_axis`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel


def _points(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} must be finite (N, 3) points, got shape {a.shape}")
    return a


def horn_matrix(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """The symmetric 4x4 matrix N of the appendix from S_ab = sum_i x1_a x2_b."""
    S = x1.T @ x2  # S[a, b] = sum_i x1[i, a] x2[i, b]
    (sxx, sxy, sxz), (syx, syy, syz), (szx, szy, szz) = S
    return np.array(
        [
            [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
            [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
            [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
            [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
        ]
    )


def absolute_orientation(x1, x2, about_centroid: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """R (3, 3), c (3,) minimising sum_i ||x2_i - R x1_i - c||^2 [001 eq. 6]; c = 0 when
    ``about_centroid`` is False (the rotation about the frame's origin, [001 eq. 9])."""
    x1, x2 = _points("x1", x1), _points("x2", x2)
    if x1.shape != x2.shape or len(x1) < 3:
        raise ConfigError(
            f"absolute_orientation: two sets of >= 3 corresponding points, got {x1.shape}, "
            f"{x2.shape}"
        )
    m1 = x1.mean(axis=0) if about_centroid else np.zeros(3)
    m2 = x2.mean(axis=0) if about_centroid else np.zeros(3)
    values, vectors = np.linalg.eigh(horn_matrix(x1 - m1, x2 - m2))
    R = Rotation.from_quat(vectors[:, np.argmax(values)], scalar_first=True).as_matrix()
    return R, (m2 - R @ m1) if about_centroid else np.zeros(3)


def hinge_angle(x1, x2, axis) -> float:
    """The rotation angle [rad] about ``axis`` (3,) through the origin best taking x1 to x2,
    both projected onto the plane normal to the axis (a 1-DOF joint)."""
    x1, x2 = _points("x1", x1), _points("x2", x2)
    a = np.asarray(axis, dtype=float)
    if a.shape != (3,) or not np.linalg.norm(a) > 0:
        raise ConfigError(f"hinge_angle: axis must be a non-zero (3,) vector, got {a}")
    a = a / np.linalg.norm(a)
    p1, p2 = x1 - np.outer(x1 @ a, a), x2 - np.outer(x2 @ a, a)
    R, _ = absolute_orientation(np.vstack([p1, a]), np.vstack([p2, a]), about_centroid=False)
    # R is a rotation about a (the axis maps to itself); read its angle
    e1 = np.cross(a, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(a, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    r = R @ e1
    return float(np.arctan2(np.dot(np.cross(e1, r), a), np.dot(e1, r)))


def _project(X: np.ndarray, cam: CameraModel, T_cam_world: np.ndarray):
    """Pixels (N, 2), the projection's Jacobians (N, 2, 3) w.r.t. world points X (N, 3) and
    the mask in_front (N,) (CameraModel.project_masked)."""
    R, t = T_cam_world[:3, :3], T_cam_world[:3, 3]
    P = X @ R.T + t
    x, y, z = P[:, 0], P[:, 1], np.maximum(P[:, 2], 1e-6)
    uv, in_front = cam.project_masked(P)
    J_cam = np.zeros((len(X), 2, 3))
    J_cam[:, 0, 0] = cam.fx / z
    J_cam[:, 0, 2] = -cam.fx * x / z**2
    J_cam[:, 1, 1] = cam.fy / z
    J_cam[:, 1, 2] = -cam.fy * y / z**2
    return uv, J_cam @ R, in_front


def scene_flow(
    points_world,
    flows_px,
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    valid=None,
    iterations: int = 3,
) -> tuple[np.ndarray, np.ndarray]:
    """3-D displacements (N, 3) [m] of points (N, 3) from their flows (V, N, 2) [px].

    valid: (V, N) bool, the views where each point is visible and its flow
    measured (default all). Gauss-Newton on the reprojection error of the
    moved point (exact for exact flows). Returns (displacements, views used
    per point (N,)); points seen in fewer than 2 views get NaN.
    """
    X = _points("points_world", points_world)
    F = np.asarray(flows_px, dtype=float)
    V, N = len(cameras), len(X)
    if F.shape != (V, N, 2) or len(T_world_cams) != V:
        raise ConfigError(
            f"scene_flow: flows must be (views={V}, points={N}, 2) with one pose per view, got "
            f"{F.shape} and {len(T_world_cams)} poses"
        )
    ok = np.ones((V, N), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    ok = ok & np.all(np.isfinite(F), axis=2)
    T_cw = [np.linalg.inv(np.asarray(T, float)) for T in T_world_cams]
    targets = []
    for v, (cam, T) in enumerate(zip(cameras, T_cw, strict=True)):
        uv, _, in_front = _project(X, cam, T)
        ok[v] &= in_front  # a point behind a camera has no flow there
        targets.append(uv + np.where(ok[v, :, None], F[v], 0.0))
    F = np.where(ok[..., None], F, 0.0)  # unmeasured flows (NaN) must not reach the sums
    d = np.zeros((N, 3))
    for _ in range(iterations):
        A = np.zeros((N, 3, 3))
        b = np.zeros((N, 3))
        for v, (cam, T) in enumerate(zip(cameras, T_cw, strict=True)):
            uv, J, _ = _project(X + d, cam, T)
            r = (targets[v] - uv) * ok[v, :, None]
            Jm = J * ok[v, :, None, None]
            A += np.einsum("nki,nkj->nij", Jm, Jm)
            b += np.einsum("nki,nk->ni", Jm, r)
        used = ok.sum(axis=0)
        solvable = used >= 2
        step = np.full((N, 3), np.nan)
        step[solvable] = np.linalg.solve(A[solvable], b[solvable][..., None])[..., 0]
        d = np.where(solvable[:, None], d + np.nan_to_num(step), np.nan)
    return d, ok.sum(axis=0)


def _articulation_system(motions_a, motions_b):
    motions_a = list(motions_a)
    motions_b = (
        [(np.eye(3), np.zeros(3))] * len(motions_a) if motions_b is None else list(motions_b)
    )
    if len(motions_a) != len(motions_b) or not motions_a:
        raise ConfigError("articulation_point: as many motions of part b as of part a, >= 1")
    A = np.vstack(
        [
            np.asarray(Ra) - np.asarray(Rb)
            for (Ra, _), (Rb, _) in zip(motions_a, motions_b, strict=True)
        ]
    )
    b = np.concatenate(
        [
            np.asarray(tb) - np.asarray(ta)
            for (_, ta), (_, tb) in zip(motions_a, motions_b, strict=True)
        ]
    )
    return A, b


def articulation_point(motions_a, motions_b=None) -> tuple[np.ndarray, float]:
    """The joint y (3,) shared by two parts, from their rigid motions, and the rms residual.

    motions_a, motions_b: sequences of (R (3, 3), t (3,)) taking each part from
    the reference frame to frame j; motions_b None: part b stays still (the
    sequential acquisition, one limb moving at a time). Needs motions about
    at least two different axes.
    """
    A, b = _articulation_system(motions_a, motions_b)
    y, _, rank, s = np.linalg.lstsq(A, b, rcond=None)
    if rank < 3 or s[-1] < 1e-3 * s[0]:
        raise ConfigError(
            "articulation_point: the motions do not fix the joint (rotations about one axis "
            "only leave it free along that axis: use articulation_axis)"
        )
    return y, float(np.sqrt(np.mean((A @ y - b) ** 2)))


def articulation_axis(motions_a, motions_b=None) -> tuple[np.ndarray, np.ndarray, float]:
    """A hinge's axis from the motions of its two parts (arguments as articulation_point):
    the point of the axis nearest the origin (3,), the unit direction (3,) — the right
    singular vector of [000 eq. 9]'s matrix with the smallest singular value — and the rms
    residual of [000 eq. 9] [m]."""
    A, b = _articulation_system(motions_a, motions_b)
    _, s, Vt = np.linalg.svd(A, full_matrices=False)
    if s[1] < 1e-3 * s[0]:
        raise ConfigError("articulation_axis: the parts hardly turn against each other")
    axis = Vt[2]
    # the least-squares point in the plane normal to the axis (rank-2 pseudo-inverse)
    y = Vt[:2].T @ ((Vt[:2] @ (A.T @ b)) / s[:2] ** 2)
    return y, axis, float(np.sqrt(np.mean((A @ y - b) ** 2)))
