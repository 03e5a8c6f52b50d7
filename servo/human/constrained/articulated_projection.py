"""Articulated constraints on independently tracked limbs ([002 §5], [002 eqs. 3–9]).

A multi-body motion Δ (6N,) stacks one small rigid motion per limb,
ξ_i = (ω_i, t_i): a point x of limb i moves to x + ω_i × x + t_i. A
spherical joint at M_ij between limbs i and j holds when both limbs move
M_ij alike [002 eq. 3]: −[M_ij]×(ω_i − ω_j) + t_i − t_j = 0, i.e. S_ij Δ = 0
with S_ij = (… [M]× −I … −[M]× I …) [002 eq. 5]. Stacking every joint's S_ij
gives Φ [002 eq. 6]; the articulated motions near the previous pose are its
nullspace, spanned by an orthonormal basis V from the SVD [002 eqs. 7–8]. The
articulated motion closest to Δ in the Mahalanobis metric of Δ's
covariance Σ is Δ̂ = P Δ with P = V (Vᵀ Σ⁻¹ V)⁻¹ Vᵀ Σ⁻¹ [002 eq. 9].
"""

from __future__ import annotations

import numpy as np

from servo.errors import ConfigError
from servo.geometry.se3 import hat


def joint_constraint_matrix(joints_m: np.ndarray, pairs: np.ndarray, n_limbs: int) -> np.ndarray:
    """Φ (3J, 6N) of [002 eq. 6] for joints (J, 3) [m] linking limbs ``pairs`` (J, 2)."""
    joints_m = np.asarray(joints_m, dtype=float).reshape(-1, 3)
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
    if len(joints_m) != len(pairs) or np.any(pairs < 0) or np.any(pairs >= n_limbs):
        raise ConfigError(
            f"joint_constraint_matrix: one limb pair (J, 2) in [0, {n_limbs}) per joint (J, 3),"
            f" got {joints_m.shape} joints and {pairs.shape} pairs"
        )
    Phi = np.zeros((3 * len(pairs), 6 * n_limbs))
    for k, ((i, j), M) in enumerate(zip(pairs, joints_m, strict=True)):
        Mx = hat(M)
        rows = slice(3 * k, 3 * k + 3)
        Phi[rows, 6 * i : 6 * i + 3], Phi[rows, 6 * i + 3 : 6 * i + 6] = Mx, -np.eye(3)
        Phi[rows, 6 * j : 6 * j + 3], Phi[rows, 6 * j + 3 : 6 * j + 6] = -Mx, np.eye(3)
    return Phi


def nullspace_basis(Phi: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """V (6N, K): an orthonormal basis of Φ's nullspace, by SVD [002 eq. 7]."""
    Phi = np.asarray(Phi, dtype=float)
    _, s, Vt = np.linalg.svd(Phi)
    rank = int(np.sum(s > tol * max(1.0, s.max(initial=0.0))))
    return Vt[rank:].T


def projection_matrix(V: np.ndarray, Sigma: np.ndarray) -> np.ndarray:
    """P = V (Vᵀ Σ⁻¹ V)⁻¹ Vᵀ Σ⁻¹ [002 eq. 9] for the covariance Σ (6N, 6N) of Δ."""
    Si = np.linalg.inv(np.asarray(Sigma, dtype=float))
    return V @ np.linalg.solve(V.T @ Si @ V, V.T @ Si)


def articulated_coordinates(
    V: np.ndarray, Sigma: np.ndarray, Delta: np.ndarray, prior: np.ndarray | None = None
) -> np.ndarray:
    """δ (K,): the minimiser of (Vδ − Δ)ᵀ Σ⁻¹ (Vδ − Δ), δ = (Vᵀ Σ⁻¹ V)⁻¹ Vᵀ Σ⁻¹ Δ
    (the coordinates of [002 eq. 9]); with ``prior`` (6N, 6N), a weak information matrix on
    the motion, the minimiser of the criterion + (Vδ)ᵀ prior (Vδ) (see
    :func:`joint_rotation_prior`)."""
    Si = np.linalg.inv(np.asarray(Sigma, dtype=float))
    H = V.T @ Si @ V
    if prior is not None:
        H = H + V.T @ prior @ V
    return np.linalg.solve(H, V.T @ Si @ np.asarray(Delta, dtype=float))


def joint_rotation_prior(
    pairs: np.ndarray, n_limbs: int, Sigma: np.ndarray, weight: float = 1e-3
) -> np.ndarray:
    """A weak information matrix (6N, 6N) against turning any joint: Σ_k λ_k G_kᵀ G_k, G_k Δ
    the joint's relative rotation ω_child − ω_parent (pairs (J, 2): parent, child), λ_k
    ``weight`` times the child's mean rotational information (trace of its block of Σ⁻¹
    over 3).

    What the points leave free — a capsule's spin about its own axis, the head's turn on a
    spherical neck — [002 eq. 9] leaves where Δ's regularised value puts it: still in the world,
    so the limb turns against its parent whenever the parent turns, and the relative
    rotations drift. With this prior a free direction follows the parent (the joint stays
    as it was); a measured one takes a share ~ ``weight`` less of its step (ICP's next
    round makes it up: at convergence Δ = 0 and the prior is void).
    """
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
    Si = np.linalg.inv(np.asarray(Sigma, dtype=float))
    prior = np.zeros((6 * n_limbs, 6 * n_limbs))
    for i, j in pairs:
        g = np.zeros((3, 6 * n_limbs))
        g[:, 6 * j : 6 * j + 3], g[:, 6 * i : 6 * i + 3] = np.eye(3), -np.eye(3)
        lam = weight * np.trace(Si[6 * j : 6 * j + 3, 6 * j : 6 * j + 3]) / 3.0
        prior += lam * g.T @ g
    return prior
