"""Constraint-based upper-body tracking on 3-D points (paper 002 §4–7).

Per frame, from the previous pose (§7): (1) every limb's rigid motion by an
ICP step against the observed points, with its covariance (servo.human.
limb_icp); (2) the articulated motion closest to it, Δ̂ = P Δ (eq. 9, Φ, V
and P from the previous pose's joints, servo.human.articulated_projection),
with a weak prior that the joints stay as they were (joint_rotation_prior:
what the points leave free, a capsule's spin, follows the parent limb);
(3) for tracker T2, the valid-pose constraint: the articulated coordinates
δ* nearest δ in the metric Vᵀ Σ⁻¹ V (eq. 11) with f(pose(δ*)) ≥ 0, f the
valid-pose SVM's decision (eq. 10), by a variant of Rosen's gradient
projection — Newton steps along ∇f back to the boundary, then descent of
eq. 11's criterion along the boundary's tangent plane, ∇f by finite
differences. The steps repeat ``iterations`` times per frame (ICP's
re-matching), the SVM step on the last. T1 is the same without step 3.

Implements the HumanTracker protocol on the frames of stereo heads
(CameraFrame.depth; servo.human.depth): joint angles are not estimated (an
empty array); joint positions are the LANDMARKS of the upper-body model.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.human.articulated_projection import (
    articulated_coordinates,
    joint_constraint_matrix,
    joint_rotation_prior,
    nullspace_basis,
)
from servo.human.body import BodyModel, rotation_matrices
from servo.human.depth import DepthBackground, depth_points
from servo.human.limb_icp import (
    LIMBS,
    UpperBody,
    apply_motions,
    close_joints,
    icp_motions,
)
from servo.human.pose_prior import ValidPoseSvm, rest_rotations, rotation_features
from servo.interfaces import CameraFrame, HumanPose, TrackStatus


@dataclass(frozen=True)
class ConstrainedConfig:
    """iterations: ICP + projection rounds per frame; gate_m: the farthest a point may be
    from the model to be matched [m]; max_points: observed points used (a fixed random
    subset when more); rosen_steps: gradient-projection iterations; margin: the decision
    value the SVM step aims at (> 0: strictly valid); fd_step: finite-difference step on δ;
    max_step, max_change: the largest restoration step and the largest change of δ the SVM
    step may make (δ in rad and m, the nullspace basis being orthonormal); prediction: the
    ICP starts from the last pose moved on by this share of the last frame's limb motions
    (0: from the last pose, as paper 002); joint_prior: the weight of the weak prior that
    a joint stays as it was (articulated_projection.joint_rotation_prior: the directions
    the points leave free follow the parent limb; 0: eq. 9 alone)."""

    iterations: int = 8
    gate_m: float = 0.06
    max_points: int = 3000
    rosen_steps: int = 10
    margin: float = 0.1
    fd_step: float = 1e-3
    max_step: float = 0.2
    max_change: float = 0.6
    prediction: float = 0.0
    joint_prior: float = 1e-3

    def __post_init__(self) -> None:
        if self.iterations < 1 or self.gate_m <= 0 or self.max_points < 10 or self.joint_prior < 0:
            raise ConfigError(f"ConstrainedConfig: bad settings {self}")


class ConstrainedBodyTracker:
    """HumanTracker: per-limb ICP + articulated projection (T1), + valid-pose SVM (T2).

    Args:
        model: the person's body model (limb shapes and the first pose's joints).
        q_start: the known pose (nq,) of the first frame.
        svm: a trained ValidPoseSvm (T2), or None (T1).
        backgrounds: depth view name -> DepthBackground, for update(frames).
        config: the iteration budget.
    """

    def __init__(
        self,
        model: BodyModel,
        q_start: np.ndarray,
        svm: ValidPoseSvm | None = None,
        backgrounds: dict[str, DepthBackground] | None = None,
        config: ConstrainedConfig | None = None,
        seed: int = 0,
    ) -> None:
        self.body, self.R, self.p = UpperBody.of_body(model, q_start)
        self.R_prev, self.p_prev = self.R, self.p
        self.svm, self.config = svm, config or ConstrainedConfig()
        self.backgrounds = dict(backgrounds or {})
        self.rest = rest_rotations(model)
        self._frame_body = {name: frame for name, frame, _ in LIMBS}
        self.rng = np.random.default_rng([seed, 0x002])
        self.last_stats: dict = {}

    # ---------------------------------------------------------------- features
    def features(self, R: np.ndarray) -> np.ndarray:
        """The valid-pose SVM's features of limb rotations R (N, 3, 3)."""
        rot = {self._frame_body[n]: R[i] for i, n in enumerate(self.body.limb_names)}
        return rotation_features(rot, self.rest)

    def decision(self, R: np.ndarray) -> float:
        """f(pose) of eq. 10 for limb rotations R (N, 3, 3) (NaN without an SVM)."""
        return float(self.svm.decision(self.features(R))[0]) if self.svm else float("nan")

    # ---------------------------------------------------------------- tracking
    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Track from the frames of stereo heads (CameraFrame.depth [m]) with a depth
        background each; colour-only frames are ignored."""
        views = {n: f for n, f in frames.items() if f.depth is not None}
        if not views:
            raise ConfigError("ConstrainedBodyTracker.update needs frames with depth")
        missing = [n for n in views if n not in self.backgrounds]
        if missing:
            raise ConfigError(f"no depth background for views {missing}")
        pts = [
            depth_points(f.depth, self.backgrounds[n].foreground(f.depth), f.camera, f.T_base_cam)
            for n, f in sorted(views.items())
        ]
        return self.update_points(np.concatenate(pts))

    def update_points(self, points_m: np.ndarray) -> HumanPose:
        """Track from the person's 3-D points (M, 3) [m] of this frame."""
        t0 = time.perf_counter()
        c = self.config
        Y = np.asarray(points_m, dtype=float)
        if Y.ndim != 2 or Y.shape[1] != 3 or not np.all(np.isfinite(Y)):
            raise ConfigError(f"points must be finite (M, 3) [m], got {Y.shape}")
        if len(Y) > c.max_points:
            Y = Y[self.rng.choice(len(Y), c.max_points, replace=False)]
        R, p = self._predicted()
        stats = {"svm_steps": 0}
        for it in range(c.iterations):
            Delta, Sigma, counts = icp_motions(self.body, R, p, Y, c.gate_m)
            joints = self.body.joints_world(R, p)[:, 0]
            Phi = joint_constraint_matrix(joints, self.body.joint_pairs, len(self.body.limb_names))
            V = nullspace_basis(Phi)
            prior = None
            if c.joint_prior > 0:
                prior = joint_rotation_prior(self.body.joint_pairs, len(R), Sigma, c.joint_prior)
            delta = articulated_coordinates(V, Sigma, Delta, prior)
            if self.svm is not None and it == c.iterations - 1:
                delta, stats["svm_steps"] = self._valid(R, p, V, Sigma, delta, prior)
            R, p = apply_motions(R, p, V @ delta)
            p = close_joints(self.body, R, p)
        self.R_prev, self.p_prev = self.R, self.p
        self.R, self.p = R, p
        matched = int(counts.sum())
        stats.update(
            matched_points=matched, points=len(Y), decision=self.decision(R),
            seconds=time.perf_counter() - t0, limb_points=counts,
        )  # fmt: skip
        self.last_stats = stats
        status = TrackStatus.OK if matched >= 0.2 * max(len(Y), 1) else TrackStatus.LOST
        return HumanPose(np.zeros(0), self.body.landmarks(R, p), status)

    def _predicted(self) -> tuple[np.ndarray, np.ndarray]:
        """The ICP's start: each limb moved on by ``prediction`` times its last frame's
        motion (a damped constant velocity), the joints closed again."""
        a = self.config.prediction
        if a == 0.0:
            return self.R, self.p
        R, p = self.R.copy(), self.p.copy()
        for i in range(len(R)):
            dR = self.R[i] @ self.R_prev[i].T
            w = Rotation.from_matrix(dR).as_rotvec() * a
            dRa = rotation_matrices(w)
            t = self.p[i] - dR @ self.p_prev[i]  # x -> dR x + t took the limb on
            R[i], p[i] = dRa @ self.R[i], dRa @ self.p[i] + a * t
        return R, close_joints(self.body, R, p)

    def _valid(self, R, p, V, Sigma, delta, prior=None) -> tuple[np.ndarray, int]:
        """δ* nearest δ (eq. 11's metric, with the joint prior's information when given)
        with f(pose(δ*)) >= margin: Rosen's gradient projection (see the module docstring)."""
        c = self.config
        H = V.T @ np.linalg.solve(Sigma, V)
        if prior is not None:
            H = H + V.T @ prior @ V

        def decisions(D):  # f for the poses of several δ (B, K) at once
            W = (D @ V.T).reshape(len(D), -1, 6)[..., :3]  # (B, N, 3) limb rotations ω
            Rn = rotation_matrices(W) @ R[None]  # (B, N, 3, 3)
            rot = {self._frame_body[n]: Rn[:, i] for i, n in enumerate(self.body.limb_names)}
            return self.svm.decision(rotation_features(rot, self.rest))

        def g(d):
            return float(decisions(d[None])[0])

        def grad(d, g0):
            return (decisions(d + np.eye(len(d)) * c.fd_step) - g0) / c.fd_step

        x, steps = delta.copy(), 0
        g0 = g(x)
        if g0 >= 0.0:
            return x, 0
        step = 1.0 / max(np.linalg.eigvalsh(H).max(), 1e-12)
        best = (g0, x.copy())
        for steps in range(1, c.rosen_steps + 1):  # noqa: B007
            n = grad(x, g0)
            nn = float(n @ n)
            if nn < 1e-12:  # far from every support vector f is flat: no direction
                break
            if g0 < c.margin:  # restoration: a Newton step towards the boundary (+ margin)
                move = (c.margin - g0) / nn * n
                x = x + move * min(1.0, c.max_step / np.linalg.norm(move))
            # descent of (x − δ)ᵀ H (x − δ) along the boundary's tangent plane
            d = -2.0 * H @ (x - delta)
            d -= (d @ n) / nn * n
            x = x + 0.5 * step * d
            off = x - delta  # never farther than max_change from the articulated estimate
            x = delta + off * min(1.0, c.max_change / max(np.linalg.norm(off), 1e-12))
            g0 = g(x)
            if g0 > best[0] or (g0 >= 0.0 and best[0] >= 0.0):
                best = (g0, x.copy())
            if g0 >= 0.0 and np.linalg.norm(d) * step < 1e-6:
                break
        return best[1], steps
