"""The upper-body model of [002] and the rigid motion of each limb by ICP [002 §4.1].

:class:`UpperBody`: six rigid limbs — torso (with the hips), head, upper
arms, forearms (with the hands) — made of the body model's capsules, each in
its own frame (the frame of one body of the model: thorax, head, humerus,
radius), linked by five spherical joints (neck, shoulders, elbows). A pose
is every limb's world rotation and position.

:func:`icp_motions`: one ICP step for all limbs at once — each observed
point goes to the nearest capsule surface within ``gate_m`` (its limb and
its closest point), and each limb's small motion ξ = (ω, t), x → x + ω × x
+ t, is the least-squares fit of its matched points — point to plane (the
distance along the capsule's normal, rows (x × n, n)) by default, or point
to point (rows (−[x]×, I)) — with its covariance Σ = s² (AᵀA)⁻¹, s² the
residual variance: the directions a limb's surface leaves free (sliding
along a forearm) get a large variance and the joints decide them. A limb
with too few points gets no motion and a covariance so large that the
joints alone decide it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError
from servo.geometry.se3 import hat
from servo.human.common.body import BodyModel, closest_on_capsules, rotation_matrices

# limb name, the body whose frame is the limb's, the bodies of its capsules
LIMBS = (
    ("torso", "thorax", ("root", "lhipjoint", "rhipjoint", "lowerback", "upperback", "thorax",
                         "lclavicle", "rclavicle")),
    ("head", "head", ("lowerneck", "upperneck", "head")),
    ("lupperarm", "lhumerus", ("lhumerus",)),
    ("lforearm", "lradius", ("lradius", "lwrist", "lhand", "lfingers", "lthumb")),
    ("rupperarm", "rhumerus", ("rhumerus",)),
    ("rforearm", "rradius", ("rradius", "rwrist", "rhand", "rfingers", "rthumb")),
)  # fmt: skip
# joint: the body whose origin it is, parent limb, child limb
JOINTS = (
    ("lowerneck", "torso", "head"),
    ("lhumerus", "torso", "lupperarm"),
    ("lradius", "lupperarm", "lforearm"),
    ("rhumerus", "torso", "rupperarm"),
    ("rradius", "rupperarm", "rforearm"),
)
LANDMARKS = ("thorax", "head", "lhumerus", "lradius", "lwrist", "rhumerus", "rradius", "rwrist")
UNSEEN_VARIANCE = 1e2  # [rad², m²]: a limb without points
MIN_LIMB_POINTS = 15  # fewer matched points than this: the limb counts as unseen


@dataclass(frozen=True)
class UpperBody:
    """Limbs, capsules and joints of [002]'s model, fixed in the limbs' frames.

    Attributes:
        limb_names: (N,); capsule_limb (C,); capsule_ends_limb (C, 2, 3) [m] and
        capsule_radius (C,) [m] in their limb's frame; joint_pairs (J, 2) parent and
        child limb; joint_limb_m (J, 2, 3) the joint in the parent's and the child's
        frame [m]; landmark_limb (K,), landmark_limb_m (K, 3) reported points [m].
    """

    limb_names: tuple[str, ...]
    capsule_limb: np.ndarray
    capsule_ends_limb: np.ndarray
    capsule_radius: np.ndarray
    joint_pairs: np.ndarray
    joint_limb_m: np.ndarray
    landmark_limb: np.ndarray
    landmark_limb_m: np.ndarray

    @classmethod
    def of_body(cls, model: BodyModel, q: np.ndarray) -> tuple[UpperBody, np.ndarray, np.ndarray]:
        """The model and its pose — rotations (N, 3, 3), positions (N, 3) [m] — at q."""
        pos, rot = model.forward(q)
        ends, radius = model.capsules_world(q)
        names = tuple(name for name, _, _ in LIMBS)
        R = np.array([rot[model.body(frame)] for _, frame, _ in LIMBS])
        p = np.array([pos[model.body(frame)] for _, frame, _ in LIMBS])
        body_limb = {model.body(b): i for i, (_, _, bodies) in enumerate(LIMBS) for b in bodies}
        keep = [c for c, b in enumerate(model.capsule_body) if b in body_limb]
        limb = np.array([body_limb[model.capsule_body[c]] for c in keep])
        local = np.einsum("cji,ckj->cki", R[limb], ends[keep] - p[limb][:, None, :])
        pairs = np.array([(names.index(a), names.index(b)) for _, a, b in JOINTS])
        joints = np.array([pos[model.body(b)] for b, _, _ in JOINTS])
        joint_local = np.stack(
            [np.einsum("jik,jk->ji", R[pairs[:, k]].transpose(0, 2, 1), joints - p[pairs[:, k]])
             for k in (0, 1)], axis=1,
        )  # fmt: skip
        lm_limb = np.array([body_limb[model.body(b)] for b in LANDMARKS])
        lm_world = np.array([pos[model.body(b)] for b in LANDMARKS])
        lm = np.einsum("kji,kj->ki", R[lm_limb], lm_world - p[lm_limb])  # R^T (x - p)
        body = cls(names, limb, local, radius[keep], pairs, joint_local, lm_limb, lm)
        return body, R, p

    def capsules_world(self, R: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(C, 2, 3) capsule ends [m] in the world for limb poses R (N, 3, 3), p (N, 3)."""
        L = self.capsule_limb
        return np.einsum("cij,ckj->cki", R[L], self.capsule_ends_limb) + p[L][:, None, :]

    def joints_world(self, R: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(J, 2, 3): each joint as its parent and as its child limb place it [m]."""
        out = np.zeros((len(self.joint_pairs), 2, 3))
        for k in (0, 1):
            L = self.joint_pairs[:, k]
            out[:, k] = np.einsum("jab,jb->ja", R[L], self.joint_limb_m[:, k]) + p[L]
        return out

    def landmarks(self, R: np.ndarray, p: np.ndarray) -> np.ndarray:
        """(K, 3) world positions [m] of the LANDMARKS."""
        L = self.landmark_limb
        return np.einsum("kab,kb->ka", R[L], self.landmark_limb_m) + p[L]


def icp_motions(
    body: UpperBody,
    R: np.ndarray,
    p: np.ndarray,
    points_m: np.ndarray,
    gate_m: float = 0.06,
    min_points: int = MIN_LIMB_POINTS,
    point_to_plane: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One ICP step: Δ (6N,) of (ω_i, t_i), its block-diagonal covariance Σ (6N, 6N) and the
    points each limb matched (N,). point_to_plane: minimise the distances along the model's
    surface normals (a limb may slide along itself freely), else the point distances."""
    Y = np.asarray(points_m, dtype=float)
    if Y.ndim != 2 or Y.shape[1] != 3:
        raise ConfigError(f"points must be (M, 3) [m], got {Y.shape}")
    N = len(body.limb_names)
    Delta, Sigma, counts = np.zeros(6 * N), np.zeros((6 * N, 6 * N)), np.zeros(N, dtype=int)
    if len(Y):
        cap, dist, X, normal = closest_on_capsules(
            Y, body.capsules_world(R, p), body.capsule_radius
        )
        ok = np.abs(dist) <= gate_m
        limb = body.capsule_limb[cap]
    for i in range(N):
        rows = slice(6 * i, 6 * i + 6)
        sel = np.flatnonzero(ok & (limb == i)) if len(Y) else np.zeros(0, dtype=int)
        counts[i] = len(sel)
        if len(sel) < min_points:
            Sigma[rows, rows] = UNSEEN_VARIANCE * np.eye(6)
            continue
        x, y = X[sel], Y[sel]
        c = x.mean(axis=0)  # centred for conditioning: ω × x + t = ω × (x − c) + t'
        if point_to_plane:  # ((x + ω × x' + t') − y) · n = 0: rows (x' × n, n)
            n = normal[sel]
            A = np.column_stack([np.cross(x - c, n), n])
            b = np.sum((y - x) * n, axis=1)
        else:  # x + ω × x' + t' = y: rows (−[x']×, I)
            A = np.zeros((3 * len(sel), 6))
            A[:, :3] = -np.vstack([hat(v) for v in x - c])
            A[:, 3:] = np.tile(np.eye(3), (len(sel), 1))
            b = (y - x).reshape(-1)
        AtA = A.T @ A
        # a direction the surface leaves free (a cylinder's axis) stays put, its variance large
        AtA_reg = AtA + 1e-6 * np.trace(AtA) / 6 * np.eye(6)
        sol = np.linalg.solve(AtA_reg, A.T @ b)
        res = b - A @ sol
        s2 = max(float(res @ res) / max(len(b) - 6, 1), 1e-8)
        # back to the origin's twist: t = t' − ω × c (and its covariance by the same map)
        J = np.eye(6)
        J[3:, :3] = hat(c)  # −ω × c = [c]× ω
        Delta[rows] = J @ sol
        Sigma[rows, rows] = J @ (s2 * np.linalg.inv(AtA_reg)) @ J.T
    return Delta, Sigma, counts


def apply_motions(R: np.ndarray, p: np.ndarray, Delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Limb poses after the small motions Δ (6N,): x → exp([ω]×) x + t for each limb."""
    D = np.asarray(Delta, dtype=float).reshape(-1, 6)
    dR = rotation_matrices(D[:, :3])
    return dR @ R, np.einsum("nij,nj->ni", dR, p) + D[:, 3:]


def close_joints(body: UpperBody, R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Positions (N, 3) with every child limb moved onto its parent's joint (the linearised
    constraint leaves a second-order gap after a finite rotation); parents first."""
    p = p.copy()
    for k, (parent, child) in enumerate(body.joint_pairs):
        at_parent = R[parent] @ body.joint_limb_m[k, 0] + p[parent]
        at_child = R[child] @ body.joint_limb_m[k, 1] + p[child]
        p[child] += at_parent - at_child
    return p
