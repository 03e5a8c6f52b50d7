"""A global search for an arm the ICP has lost, on the points the trunk leaves.

[002]'s ICP matches each point to the model within a gate (6 cm): an arm that lost its
points — lying along the torso, whose points it then takes, or started beside where the
arm is — never finds them again. The search turns each upper arm about its shoulder,
then each forearm about its elbow, to every direction of a lattice on the sphere (and
the best one's neighbourhood), and keeps a turn where the arm explains more of the
points that the trunk does not explain.

An arm is judged as two sticks — shoulder to elbow, elbow to palm, cylinders of the
limbs' mean radii — so a turn, which leaves the limb's spin arbitrary, is judged by
where it puts the arm, not by where it puts the hand's flat shape; the ICP then
settles the spin. Every candidate of a stage is scored at once (vectorised).
"""

from __future__ import annotations

import numpy as np

from servo.human.common.body import closest_on_capsules

# 128 directions evenly over the sphere (a Fibonacci lattice, about 18° apart)
_k = np.arange(128) + 0.5
_z = 1.0 - 2.0 * _k / 128
_phi = np.pi * (1.0 + 5**0.5) * _k
LATTICE = np.column_stack(
    [np.sqrt(1 - _z**2) * np.cos(_phi), np.sqrt(1 - _z**2) * np.sin(_phi), _z]
)
REFINE_RAD = np.radians(8.0)  # the second stage: 8 directions this far around the best


def around(d: np.ndarray, angle: float) -> np.ndarray:
    """(8, 3): unit directions ``angle`` [rad] off the unit direction d, evenly around it."""
    a = np.cross(d, [1.0, 0.0, 0.0] if abs(d[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(d, a)
    phi = np.arange(8) * np.pi / 4
    ring = np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
    return np.cos(angle) * d + np.sin(angle) * ring


def rotations_between(a: np.ndarray, D: np.ndarray) -> np.ndarray:
    """(C, 3, 3): the smallest rotations taking the direction a (3,) onto each unit D (C, 3)."""
    a = a / np.linalg.norm(a)
    v = np.cross(a, D)
    s = np.linalg.norm(v, axis=1)
    c = D @ a
    k = np.where(s[:, None] > 1e-9, v / np.maximum(s, 1e-12)[:, None], _perpendicular(a))
    K = np.zeros((len(D), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    angle = np.arctan2(s, c)
    return (
        np.eye(3) + np.sin(angle)[:, None, None] * K + (1 - np.cos(angle))[:, None, None] * (K @ K)
    )


def _perpendicular(a: np.ndarray) -> np.ndarray:
    p = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    return p / np.linalg.norm(p)


def stick_sums(sticks: np.ndarray, radius: np.ndarray, P: np.ndarray, clip_m: float) -> np.ndarray:
    """(C,): for each candidate's sticks (C, S, 2, 3) [m] of radii (S,) [m], the sum over
    the points P (N, 3) of their distance to the nearest stick's surface, clipped at
    clip_m."""
    a, b = sticks[:, :, 0], sticks[:, :, 1]  # (C, S, 3)
    ab = b - a
    rel = P[None, None] - a[:, :, None]  # (C, S, N, 3)
    t = (
        np.einsum("csnk,csk->csn", rel, ab)
        / np.maximum(np.einsum("csk,csk->cs", ab, ab), 1e-12)[..., None]
    )
    t = np.clip(t, 0.0, 1.0)
    closest = a[:, :, None] + t[..., None] * ab[:, :, None]
    d = np.linalg.norm(P[None, None] - closest, axis=-1) - radius[None, :, None]  # (C, S, N)
    return np.sum(np.minimum(np.abs(np.min(d, axis=1)), clip_m), axis=1)


def free_points(body, R: np.ndarray, p: np.ndarray, P: np.ndarray, explained_m: float):
    """The points (M, 3) of P that the trunk (torso and head limbs) does not explain."""
    names = body.limb_names
    trunk = np.isin(body.capsule_limb, [names.index("torso"), names.index("head")])
    ends = body.capsules_world(R, p)[trunk]
    return P[closest_on_capsules(P, ends, body.capsule_radius[trunk])[1] > explained_m]


def best_direction(
    candidates,
    fixed: np.ndarray,
    radius: np.ndarray,
    P: np.ndarray,
    clip_m: float,
    current: float,
    gain_m: float,
):
    """The direction (3,) and variant whose sticks explain P best, if better than
    ``current`` by gain_m, else None. ``candidates(D)`` -> (variants V, C, 2, 2, 3): the
    moved arm's two sticks for directions D (C, 3); ``fixed`` (F, 2, 3) the other sticks."""
    best = (current - gain_m, None, None)
    directions = LATTICE
    for _stage in range(2):
        moved = candidates(directions)  # (V, C, 2, 2, 3)
        V, C = moved.shape[:2]
        sticks = np.concatenate(
            [moved.reshape(V * C, 2, 2, 3), np.broadcast_to(fixed, (V * C, *fixed.shape))], 1
        )
        scores = stick_sums(sticks, radius, P, clip_m)
        k = int(np.argmin(scores))
        if scores[k] < best[0]:
            best = (float(scores[k]), directions[k % C], k // C)
        if best[1] is None:
            return None
        directions = around(best[1], REFINE_RAD)
    return best[1], best[2]
