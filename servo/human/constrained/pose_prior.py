"""A learned classifier of valid human poses [002 §6.1–6.2].

Features [002 §6.2]: the orientation of the torso with respect to the world and
the relative orientations of connected limbs, for [002]'s upper-body
model — torso, head, upper arms, forearms. Each is a rotation vector [rad]
measured from the model's zero pose (all hinges at their reference), the
torso's with its heading about the vertical removed (turning on the spot
does not make a pose valid or invalid): 6 x 3 = 18 numbers.

The classifier is a support vector machine with a Gaussian kernel
k(x, x_i) = exp(-||x - x_i||^2 / (2 sigma^2)) (scikit-learn's SVC with
gamma = 1 / (2 sigma^2)); its decision function f [002 eq. 10] is positive on
valid poses. Positives come from motion capture, negatives from random
joint angles (:func:`random_poses`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.geometry.se3 import so3_log_many
from servo.human.common.body import BodyModel

# (parent, child) bodies of humanoid_CMU whose relative orientation is a feature; the
# first entry is the torso, measured against the world
LIMB_PAIRS = (
    (None, "thorax"),
    ("thorax", "head"),
    ("thorax", "lhumerus"),
    ("lhumerus", "lradius"),
    ("thorax", "rhumerus"),
    ("rhumerus", "rradius"),
)


def zero_pose(model: BodyModel) -> np.ndarray:
    """(nq,) the model's zero pose: at the origin, unturned, every hinge at its reference."""
    q_zero = np.zeros(model.nq)
    q_zero[3] = 1.0
    q_zero[model.joint_qadr] = model.joint_ref
    return q_zero


def rest_rotations(model: BodyModel, pairs=LIMB_PAIRS) -> dict[str, np.ndarray]:
    """Body name -> rotation (3, 3) in the world at the model's zero pose (all hinges at
    their reference), for the bodies of ``pairs``."""
    _, rot0 = model.forward(zero_pose(model))
    names = {n for pair in pairs for n in pair if n is not None}
    return {n: rot0[model.body(n)] for n in names}


def rotation_features(
    rotations: dict[str, np.ndarray], rest: dict[str, np.ndarray], pairs=LIMB_PAIRS
) -> np.ndarray:
    """Features of poses from their bodies' world rotations — (3, 3) each for one pose,
    giving (3 x len(pairs),), or (B, 3, 3) for B poses, giving (B, 3 x len(pairs)) — and
    the rest rotations (see the module docstring)."""
    single = np.ndim(next(iter(rotations.values()))) == 2
    rot = {n: np.asarray(r, dtype=float).reshape(-1, 3, 3) for n, r in rotations.items()}
    B = len(next(iter(rot.values())))
    rels = np.zeros((B, len(pairs), 3, 3))
    for k, (p, c) in enumerate(pairs):
        if p is None:  # the torso in the world, its heading removed
            R = rot[c] @ rest[c].T
            heading = np.arctan2(R[:, 1, 0], R[:, 0, 0])
            unturn = Rotation.from_rotvec(-heading[:, None] * [0.0, 0.0, 1.0]).as_matrix()
            rel = unturn @ R  # the torso turned back by its heading about the vertical
        else:
            rel = (rot[p].transpose(0, 2, 1) @ rot[c]) @ (rest[p].T @ rest[c]).T
        rels[:, k] = rel
    out = so3_log_many(rels).reshape(B, 3 * len(pairs))  # one batched log for all pairs
    return out[0] if single else out


def mirrored_rotations(
    rotations: dict[str, np.ndarray], rest: dict[str, np.ndarray], lateral: np.ndarray
) -> dict[str, np.ndarray]:
    """The body rotations (3, 3) of the pose mirrored left for right: each body's turn from
    its rest rotation, Δ_b = R_b r_bᵀ, reflected in the body's mid-plane (normal
    ``lateral`` (3,), the rest pose's left-right axis in the world: M = I − 2 n nᵀ) and
    given to its mirror body (l... <-> r...): R'_b' = M Δ_b M r_b'. A mirrored human pose
    is as valid as the pose; the rest pose must be left-right symmetric."""
    n = np.asarray(lateral, dtype=float) / np.linalg.norm(lateral)
    M = np.eye(3) - 2.0 * np.outer(n, n)

    def mirror_of(b: str) -> str:
        other = {"l": "r", "r": "l"}.get(b[:1], "") + b[1:]
        return other if other in rest and other != b else b

    return {b: M @ (rotations[mirror_of(b)] @ rest[mirror_of(b)].T) @ M @ rest[b] for b in rest}


def lateral_axis(model: BodyModel) -> np.ndarray:
    """(3,) unit left-right axis of the model's zero pose (right shoulder to left) [world]."""
    pos, _ = model.forward(zero_pose(model))
    d = pos[model.body("lhumerus")] - pos[model.body("rhumerus")]
    return d / np.linalg.norm(d)


def pose_features(
    model: BodyModel, poses: np.ndarray, pairs=LIMB_PAIRS, mirror: bool = False
) -> np.ndarray:
    """(N, 3 x len(pairs)) features of poses (N, nq) (see the module docstring); mirror:
    of the poses mirrored left for right (:func:`mirrored_rotations`), to double a
    library of valid poses."""
    Q = np.atleast_2d(np.asarray(poses, dtype=float))
    if Q.shape[1] != model.nq:
        raise ConfigError(f"pose_features: poses must be (N, {model.nq}), got {Q.shape}")
    rest = rest_rotations(model, pairs)
    lateral = lateral_axis(model) if mirror else None
    out = np.zeros((len(Q), 3 * len(pairs)))
    for n, q in enumerate(Q):
        _, rot = model.forward(q)
        R = {b: rot[model.body(b)] for b in rest}
        if mirror:
            R = mirrored_rotations(R, rest, lateral)
        out[n] = rotation_features(R, rest, pairs)
    return out


def random_poses(
    model: BodyModel, hinge_ranges: np.ndarray, n: int, rng: np.random.Generator
) -> np.ndarray:
    """(n, nq) poses with every hinge uniform in its range (J, 2) [rad] and the root turned
    uniformly at random ([002 §6.2]'s negatives)."""
    ranges = np.asarray(hinge_ranges, dtype=float)
    if ranges.shape != (len(model.joint_names), 2) or np.any(ranges[:, 1] < ranges[:, 0]):
        raise ConfigError(
            f"random_poses: hinge_ranges must be ({len(model.joint_names)}, 2) low <= high"
        )
    Q = np.zeros((n, model.nq))
    Q[:, 2] = 1.0
    xyzw = Rotation.random(n, random_state=rng).as_quat()
    Q[:, 3:7] = np.column_stack([xyzw[:, 3], xyzw[:, :3]])  # (w, x, y, z) as qpos
    Q[:, model.joint_qadr] = rng.uniform(ranges[:, 0], ranges[:, 1], (n, len(ranges)))
    return Q


NEGATIVE_HINGES = ("joint-ranges", "full-turn")


def negative_ranges(joint_ranges: np.ndarray, hinges: str) -> np.ndarray:
    """(J, 2) ranges [rad] to draw the random negatives' hinges from: ``"joint-ranges"`` —
    the model's joint ranges (J, 2), so a negative is a pose a body can take; ``"full-turn"``
    — every hinge over [−π, π] ([002 §6.2]: "randomly generated angles for each joint"),
    so the negatives lie mostly beyond what a body can do and the valid region reaches
    past the library's poses."""
    ranges = np.asarray(joint_ranges, dtype=float)
    if ranges.ndim != 2 or ranges.shape[1] != 2:
        raise ConfigError(f"negative_ranges: joint_ranges must be (J, 2), got {ranges.shape}")
    if hinges == "joint-ranges":
        return ranges
    if hinges == "full-turn":
        return np.tile([-np.pi, np.pi], (len(ranges), 1))
    raise ConfigError(f"negative_ranges: hinges must be one of {NEGATIVE_HINGES}, got {hinges!r}")


@dataclass
class ValidPoseSvm:
    """Gaussian-kernel SVM on pose features: f(x) > 0 for a valid pose [002 eq. 10].

    Attributes:
        C: the error cost; sigma: the kernel width [rad, in feature units].
    """

    C: float = 100.0
    sigma: float = 1.0

    def __post_init__(self) -> None:
        if self.C <= 0 or self.sigma <= 0:
            raise ConfigError(f"ValidPoseSvm: C and sigma must be > 0, got {self.C}, {self.sigma}")
        self._svm = None

    def fit(self, valid: np.ndarray, invalid: np.ndarray) -> ValidPoseSvm:
        """Train on features of valid (N, F) and invalid (M, F) poses."""
        from sklearn.svm import SVC

        X = np.vstack([valid, invalid])
        y = np.r_[np.ones(len(valid)), -np.ones(len(invalid))]
        self._svm = SVC(C=self.C, kernel="rbf", gamma=1.0 / (2.0 * self.sigma**2)).fit(X, y)
        # [002 eq. 10] evaluated here, not through scikit-learn's input checks (the T2 tracker asks
        # for f some 20 times a frame): f(x) = Σ αᵢ yᵢ k(x, xᵢ) + b over the support vectors
        self._sv = self._svm.support_vectors_
        self._sv_sq = np.einsum("ij,ij->i", self._sv, self._sv)
        self._alpha_y = self._svm.dual_coef_[0]
        self._b = float(self._svm.intercept_[0])
        self._gamma = 1.0 / (2.0 * self.sigma**2)
        return self

    @property
    def n_support(self) -> int:
        self._check()
        return int(self._svm.n_support_.sum())

    def decision(self, features: np.ndarray) -> np.ndarray:
        """(N,) f(x) of [002 eq. 10]: the signed distance-like score, > 0 valid."""
        return self._weights(features, "decision")[1].sum(axis=1) + self._b

    def decision_gradient(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """f(x) (N,) of [002 eq. 10] and its gradient ∂f/∂x (N, F): for the Gaussian kernel
        ∇f(x) = −2γ Σ αᵢ yᵢ k(x, xᵢ) (x − xᵢ), γ = 1 / (2σ²)."""
        X, w = self._weights(features, "decision_gradient")
        grad = -2.0 * self._gamma * (w.sum(axis=1)[:, None] * X - w @ self._sv)
        return w.sum(axis=1) + self._b, grad

    def _weights(self, features: np.ndarray, caller: str) -> tuple[np.ndarray, np.ndarray]:
        """The features as (N, F) and αᵢ yᵢ k(x, xᵢ) (N, S) over the support vectors."""
        self._check()
        X = np.atleast_2d(np.asarray(features, dtype=float))
        if X.ndim != 2 or X.shape[1] != self._sv.shape[1]:
            raise ConfigError(
                f"ValidPoseSvm.{caller}: features must be (N, {self._sv.shape[1]}), got {X.shape}"
            )
        d2 = np.einsum("ij,ij->i", X, X)[:, None] + self._sv_sq[None] - 2.0 * X @ self._sv.T
        return X, np.exp(-self._gamma * np.maximum(d2, 0.0)) * self._alpha_y

    def _check(self) -> None:
        if self._svm is None:
            raise ConfigError("ValidPoseSvm: fit() first")
