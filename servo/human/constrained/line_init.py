"""Initial upper-body pose by fitting three lines to the 3-D points [002 §7].

The person stands in a canonical configuration — upright, arms stretched
sideways (the body model's rest pose) — somewhere in the scene, facing the
stereo head. The torso's line is the vertical through the median of the
points near the vertical through their centroid, above the hips; the points
farther than ``arm_reach_m`` from that axis at shoulder height and above
are the arms, split by the side of the torso they lie on; each arm's line
is their principal axis (or, where that axis points more than 45° away
from the torso — an arm seen only in part — the line from the torso
through them). A stereo head sees the front of the body only, so the lines
are moved back, away from it, by the model's torso and arm radii. The pose
is the rest pose turned about the vertical so its shoulders face the two
arms, moved so its shoulders' midpoint lies on the torso line at the
height where the arm lines reach the shoulders, and each arm turned about
its shoulder onto its line (upper arm and forearm together: stretched).
"""

from __future__ import annotations

import numpy as np

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.human.constrained.limb_icp import UpperBody


def _principal_axis(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = P.mean(axis=0)
    _, _, Vt = np.linalg.svd(P - c, full_matrices=False)
    return c, Vt[0]


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector a onto unit vector b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v, c = np.cross(a, b), float(a @ b)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0])
        return so3_exp(np.pi * axis / np.linalg.norm(axis))
    return so3_exp(np.arctan2(s, c) * v / s)


def fit_lines(
    points_m: np.ndarray, arm_reach_m: float = 0.3, min_arm_points: int = 20
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The three lines: name ("torso", "left", "right" arm as seen from the first arm's
    side: "a", "b") -> (a point (3,), a unit direction (3,)) [m]."""
    P = np.asarray(points_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 3 * min_arm_points:
        raise ConfigError(
            f"fit_lines: need (M, 3) points, M >= {3 * min_arm_points}, got {P.shape}"
        )
    centre = np.median(P[:, :2], axis=0)
    radial = np.linalg.norm(P[:, :2] - centre, axis=1)
    z_lo, z_hi = np.percentile(P[:, 2], [5, 95])
    height = z_hi - z_lo
    trunk = (radial < 0.5 * arm_reach_m) & (P[:, 2] > z_lo + 0.5 * height)
    # the canonical pose stands upright: the torso's line is vertical through the trunk's
    # median (its principal axis tilts with the head and the clavicles)
    c_t, d_t = np.median(P[trunk], axis=0), np.array([0.0, 0.0, 1.0])
    # distance from the torso line, at the arms' height (above the trunk's middle)
    rel = P - c_t
    off = rel - np.outer(rel @ d_t, d_t)
    arms = (np.linalg.norm(off, axis=1) > arm_reach_m) & (P[:, 2] > z_lo + 0.6 * height)
    if arms.sum() < 2 * min_arm_points:
        raise ConfigError("fit_lines: no stretched arms found (the canonical pose is needed)")
    _, side = _principal_axis(off[arms])  # the line through both arms, across the torso
    s = off[arms] @ side
    out = {"torso": (c_t, d_t)}
    for name, sel in (("a", s > 0), ("b", s < 0)):
        if sel.sum() < min_arm_points:
            raise ConfigError(f"fit_lines: arm {name} has {int(sel.sum())} points")
        c, d = _principal_axis(P[arms][sel])
        outward = off[arms][sel].mean(axis=0)
        outward /= np.linalg.norm(outward)
        d = d if d @ outward > 0 else -d
        if d @ outward < np.cos(np.radians(45)):  # a part-hidden arm's points are a blob:
            d = outward  # the line from the torso through them
        out[name] = (c, d)
    return out


def _shoulder_point(line, c_t: np.ndarray, half_width: float) -> np.ndarray:
    """The point of an arm's line (point, direction) at horizontal distance half_width from
    the vertical through c_t, on the torso's side of the line's point."""
    c, d = line
    h0, hd = (c - c_t)[:2], d[:2]
    a, b, cc = hd @ hd, 2 * h0 @ hd, h0 @ h0 - half_width**2
    disc = b * b - 4 * a * cc
    if a < 1e-12 or disc < 0:  # the line never comes that close: its nearest point
        s = -b / (2 * a) if a > 1e-12 else 0.0
    else:
        roots = ((-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a))
        s = min(roots, key=abs)
    return c + s * d


def _horizontal(v: np.ndarray) -> np.ndarray:
    h = np.array([v[0], v[1], 0.0])
    return h / max(np.linalg.norm(h), 1e-12)


def initial_pose(
    body: UpperBody,
    R_rest: np.ndarray,
    p_rest: np.ndarray,
    points_m: np.ndarray,
    toward_camera: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Limb rotations (N, 3, 3) and positions (N, 3) [m] from the points of a person in
    the canonical pose, given the model's rest-pose limb poses and the horizontal direction
    (3,) from the person toward the stereo head (the person faces it: lines alone cannot
    tell front from back)."""
    lines = fit_lines(points_m)
    names = body.limb_names
    up_i, fo_i = (
        [names.index(n) for n in ("lupperarm", "rupperarm")],
        [names.index(n) for n in ("lforearm", "rforearm")],
    )
    J = body.joints_world(R_rest, p_rest)[:, 0]
    shoulders, elbows = J[[1, 3]], J[[2, 4]]  # left, right (limb_icp.JOINTS order)
    z = np.array([0.0, 0.0, 1.0])
    lateral_rest = _horizontal(shoulders[0] - shoulders[1])  # right to left shoulder
    across = _horizontal(lines["a"][0] - lines["b"][0])
    sign = 1.0 if np.cross(across, z) @ np.asarray(toward_camera, float) > 0 else -1.0
    left, right = (lines["a"], lines["b"]) if sign > 0 else (lines["b"], lines["a"])
    c_t, d_t = lines["torso"]
    # the points are the surfaces the camera sees, in front of the limbs' axes by the
    # limbs' radii: the lines go back by them, away from the camera
    back = -_horizontal(np.asarray(toward_camera, dtype=float))
    radius = {n: float(np.mean(body.capsule_radius[body.capsule_limb == names.index(n)]))
              for n in ("torso", "lupperarm")}  # fmt: skip
    c_t = c_t + radius["torso"] * back
    left = (left[0] + radius["lupperarm"] * back, left[1])
    right = (right[0] + radius["lupperarm"] * back, right[1])
    target = sign * across
    yaw = np.arctan2(np.cross(lateral_rest, target) @ z, lateral_rest @ target)
    R_yaw = so3_exp(yaw * z)
    R_g = _rotation_between(z, d_t) @ R_yaw
    # each shoulder where its arm's line comes within the model's half shoulder width of
    # the torso's line; the shoulders' midpoint on the torso line at their mean height
    half_width = 0.5 * float(np.linalg.norm(shoulders[0] - shoulders[1]))
    heights = [_shoulder_point(line, c_t, half_width)[2] for line in (left, right)]
    mid_world = np.array([c_t[0], c_t[1], float(np.mean(heights))])
    t_g = mid_world - R_g @ shoulders.mean(axis=0)
    R = np.einsum("ij,njk->nik", R_g, R_rest)
    p = p_rest @ R_g.T + t_g
    for k, line in enumerate((left, right)):
        shoulder, elbow = R_g @ shoulders[k] + t_g, R_g @ elbows[k] + t_g
        turn = _rotation_between(elbow - shoulder, line[1])
        for limb in (up_i[k], fo_i[k]):
            R[limb] = turn @ R[limb]
            p[limb] = turn @ (p[limb] - shoulder) + shoulder
    return R, p
