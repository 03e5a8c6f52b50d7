"""Constraint-based upper-body tracking on 3-D points [002 §4–7].

Per frame, from the previous pose [002 §7]: (1) every limb's rigid motion by an
ICP step against the observed points, with its covariance (servo.human.
limb_icp); (2) the articulated motion closest to it, Δ̂ = P Δ ([002 eq. 9], Φ, V
and P from the previous pose's joints, servo.human.constrained.articulated_projection),
with a weak prior that the joints stay as they were (joint_rotation_prior:
what the points leave free, a capsule's spin, follows the parent limb);
(3) for tracker T2, the valid-pose constraint: the articulated coordinates
δ* nearest δ in the metric Vᵀ Σ⁻¹ V [002 eq. 11] with f(pose(δ*)) ≥ 0, f the
valid-pose SVM's decision [002 eq. 10], by Rosen's gradient projection in
[002 eq. 11]'s metric (see ``_valid``): the directions the points leave free — a
limb's spin, which the articulated model's spherical joints do not tie to
anything, a limb hidden from the camera — are cheap in that metric, so the
SVM sets them and the measured ones stay. The steps repeat ``iterations``
times per frame (ICP's re-matching), the SVM step in each of the last
``svm_rounds`` (all, by default: a spin left to drift for a frame's rounds
makes a pose that is right where the points are invalid for the SVM, and
the SVM step then moves the measured limbs too). T1 is the same without
step 3.

Implements the HumanTracker protocol on the frames of stereo heads
(CameraFrame.depth; servo.human.common.depth): joint angles are not estimated (an
empty array); joint positions are the LANDMARKS of the upper-body model.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.human.common.body import BodyModel, rotation_matrices
from servo.human.common.depth import DepthBackground, person_points
from servo.human.constrained.articulated_projection import (
    articulated_coordinates,
    joint_constraint_matrix,
    joint_rotation_prior,
    nullspace_basis,
)
from servo.human.constrained.limb_icp import (
    LANDMARKS,
    LIMBS,
    UpperBody,
    apply_motions,
    close_joints,
    icp_motions,
)
from servo.human.constrained.pose_prior import ValidPoseSvm, rest_rotations, rotation_features
from servo.interfaces import CameraFrame, HumanPose, TrackStatus


@dataclass(frozen=True)
class ConstrainedConfig:
    """iterations: ICP + projection rounds per frame; gate_m: the farthest a point may be
    from the model to be matched [m]; max_points: observed points used (a fixed random
    subset when more); rosen_steps: gradient-projection iterations per round; svm_rounds:
    T2's SVM step in each of the last this many rounds (of ``iterations``); margin: the decision
    value the SVM step aims at (> 0: strictly valid); fd_step: finite-difference step on δ
    for the features' Jacobian, taken again after the iterate moved jacobian_radius;
    max_step, max_change: the largest gradient-projection step and the largest change of δ the SVM
    step may make (δ in rad and m, the nullspace basis being orthonormal); prediction: the
    ICP starts from the last pose moved on by this share of the last frame's limb motions
    (0: from the last pose, as [002]); joint_prior: the weight of the weak prior that
    a joint stays as it was (articulated_projection.joint_rotation_prior: the directions
    the points leave free follow the parent limb; 0: [002 eq. 9] alone); svm_gate: the
    largest [002 eq. 11] criterion (δ* − δ)ᵀ H (δ* − δ) the SVM step may cost in a round: the
    valid pose must lie within the points' uncertainty (25: the 75th percentile of χ² with the 21
    articulated dimensions); a dearer one contradicts them — the library does not cover
    the activity (a dance no training clip shows) — and δ stays (inf: [002 eq. 11] alone)."""

    iterations: int = 8
    gate_m: float = 0.06
    max_points: int = 3000
    rosen_steps: int = 5
    margin: float = 0.1
    fd_step: float = 1e-3
    max_step: float = 0.2
    max_change: float = 0.6
    prediction: float = 0.0
    joint_prior: float = 1e-3
    svm_rounds: int = 8
    jacobian_radius: float = 0.25
    svm_gate: float = 25.0

    def __post_init__(self) -> None:
        if (
            self.iterations < 1 or self.gate_m <= 0 or self.max_points < 10
            or self.joint_prior < 0 or not 0 <= self.svm_rounds <= self.iterations
            or self.rosen_steps < 1 or self.jacobian_radius <= 0 or not self.svm_gate >= 0
        ):  # fmt: skip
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
        """f(pose) of [002 eq. 10] for limb rotations R (N, 3, 3) (NaN without an SVM)."""
        return float(self.svm.decision(self.features(R))[0]) if self.svm else float("nan")

    # ---------------------------------------------------------------- tracking
    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Track from the frames of stereo heads (CameraFrame.depth [m]) with a depth
        background each; colour-only frames are ignored."""
        return self.update_points(person_points(frames, self.backgrounds))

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
        stats = {"svm_steps": 0, "svm_cost": 0.0, "svm_rejected": 0}
        for it in range(c.iterations):
            Delta, Sigma, counts = icp_motions(self.body, R, p, Y, c.gate_m)
            joints = self.body.joints_world(R, p)[:, 0]
            Phi = joint_constraint_matrix(joints, self.body.joint_pairs, len(self.body.limb_names))
            V = nullspace_basis(Phi)
            prior = None
            if c.joint_prior > 0:
                prior = joint_rotation_prior(self.body.joint_pairs, len(R), Sigma, c.joint_prior)
            delta = articulated_coordinates(V, Sigma, Delta, prior)
            if self.svm is not None and it >= c.iterations - c.svm_rounds:
                valid, n_steps, cost = self._valid(R, p, V, Sigma, delta, prior)
                stats["svm_steps"] += n_steps
                stats["svm_cost"] = max(stats["svm_cost"], cost)
                if cost <= c.svm_gate:  # else the library does not cover what the points show
                    delta = valid
                else:
                    stats["svm_rejected"] += 1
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
        return HumanPose(np.zeros(0), self.body.landmarks(R, p), status, LANDMARKS)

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

    def _valid(self, R, p, V, Sigma, delta, prior=None) -> tuple[np.ndarray, int, float]:
        """δ* nearest δ in the metric of [002 eq. 11], H = Vᵀ Σ⁻¹ V (+ the joint prior's
        information), with f(pose(δ*)) >= margin: Rosen's gradient projection in the metric H.

        Each step linearises f at the iterate x — n = ∇_δ f = Jᵀ ∇f, ∇f the SVM's analytic
        gradient in feature space, J = ∂features/∂δ by finite differences (taken again once
        x has moved ``jacobian_radius`` from where it was taken) — and goes to the minimiser
        of [002 eq. 11] on the linearised boundary f(x) + n·(y − x) = margin:
        y = δ + H⁻¹n (margin − f(x) − n·(δ − x)) / (nᵀH⁻¹n), the restoration onto the
        boundary and the descent along it in one move (for the quadratic criterion of
        [002 eq. 11] the projected-gradient step in the metric H lands there). In this metric
        a direction the points leave free (a limb's spin, a limb without points) is cheap, so
        the SVM decides it; a well-measured one is dear and stays. Steps are capped at max_step and
        the change of δ at max_change. Returns the feasible iterate of least cost (else the
        one of largest f), the steps taken and its cost (δ* − δ)ᵀ H (δ* − δ)."""
        c = self.config
        H = V.T @ np.linalg.solve(Sigma, V)
        if prior is not None:
            H = H + V.T @ prior @ V
        H_inv = np.linalg.inv(H)

        def features(D):  # the SVM's features of the poses of several δ (B, K) at once
            W = (D @ V.T).reshape(len(D), -1, 6)[..., :3]  # (B, N, 3) limb rotations ω
            Rn = rotation_matrices(W) @ R[None]  # (B, N, 3, 3)
            rot = {self._frame_body[n]: Rn[:, i] for i, n in enumerate(self.body.limb_names)}
            return rotation_features(rot, self.rest)

        def jacobian(x, feat_x):  # (K, F): ∂features/∂δ at x
            return (features(x + np.eye(len(x)) * c.fd_step) - feat_x) / c.fd_step

        x, steps = delta.copy(), 0
        feat = features(x[None])
        f_x, grad = (v[0] for v in self.svm.decision_gradient(feat))
        if f_x >= 0.0:
            return x, 0, 0.0
        x_J, J = x, jacobian(x, feat)
        best = (f_x, np.inf, x)  # (f, cost, δ*)
        for steps in range(1, c.rosen_steps + 1):  # noqa: B007
            if np.linalg.norm(x - x_J) > c.jacobian_radius:
                x_J, J = x, jacobian(x, feat)
            n = J @ grad
            Hn = H_inv @ n
            nHn = float(n @ Hn)
            if nHn < 1e-12:  # far from every support vector f is flat: no direction
                break
            lack = c.margin - f_x - float(n @ (delta - x))  # what δ itself lacks, linearised
            move = delta + Hn * (max(lack, 0.0) / nHn) - x
            size = float(np.linalg.norm(move))
            x = x + move * min(1.0, c.max_step / max(size, 1e-12))
            off = x - delta  # never farther than max_change from the articulated estimate
            x = delta + off * min(1.0, c.max_change / max(float(np.linalg.norm(off)), 1e-12))
            feat = features(x[None])
            f_x, grad = (v[0] for v in self.svm.decision_gradient(feat))
            cost = float((x - delta) @ H @ (x - delta))
            if (cost < best[1]) if min(f_x, best[0]) >= 0.0 else (f_x > best[0]):
                best = (f_x, cost, x.copy())
            if size < 1e-6:
                break
        x = best[2]
        return x, steps, float((x - delta) @ H @ (x - delta))
