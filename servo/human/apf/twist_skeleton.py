"""The 15-segment, 42-DOF articulated model of [003 §IV-B], in twists.

State χ (42,): the global translation t [m] [003 eq. 1], three global rotation
angles about the world axes through the root joint, then 36 joint angles
[rad]: 3 each at the waist (upper body), neck, shoulders, elbows and hips,
2 each at the wrists, knees and ankles (the paper gives wrist, knee and
ankle 2 DOF and shoulder, hip, neck and upper body 3; the 36 − 34 = 2 left
over go to the elbows). Every rotation is a twist about a fixed axis ω
through a fixed joint point J of the template pose, exp(ξθ) =
[R(ω, θ), (I − R) J] ([003 eq. 2], the pure-rotation case), and segment i moves
by the product of the twists on its path from the root [003 eq. 3]:
T_i = T_G · Π_{j ∈ k(i)} exp(ξ_j θ_j). χ = 0 is the template pose.

The skeleton comes from the tracker's body model posed at the known first
frame (the paper extracts it from the template mesh or takes it from the
user): joint centres are body origins, the 3-DOF axes are the joint body's
frame axes, the 2-DOF axes its hinges where the body model has them (the
knee's second axis is the shank's long axis).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from servo.errors import ConfigError
from servo.human.common.body import BodyModel, axis_angle_matrices

N_GLOBAL = 6  # translation (3) + global rotation (3)

# name, parent segment, the body model's bodies, joint body, distal body (None: a leaf),
# axes of the joint's DOFs: "x"/"y"/"z" the joint body's frame axes, a hinge name, or
# "bone" (the segment's long axis)
_SEGMENTS = (
    ("pelvis", None, ("root", "lhipjoint", "rhipjoint"), "root", "lowerback", ()),
    ("chest", "pelvis",
     ("lowerback", "upperback", "thorax", "lowerneck", "lclavicle", "rclavicle"),
     "lowerback", "upperneck", ("x", "y", "z")),
    ("head", "chest", ("upperneck", "head"), "upperneck", None, ("x", "y", "z")),
    ("lupperarm", "chest", ("lhumerus",), "lhumerus", "lradius", ("x", "y", "z")),
    ("lforearm", "lupperarm", ("lradius",), "lradius", "lwrist", ("x", "y", "z")),
    ("lhand", "lforearm", ("lwrist", "lhand", "lfingers", "lthumb"), "lwrist", None,
     ("lhandrz", "lhandrx")),
    ("rupperarm", "chest", ("rhumerus",), "rhumerus", "rradius", ("x", "y", "z")),
    ("rforearm", "rupperarm", ("rradius",), "rradius", "rwrist", ("x", "y", "z")),
    ("rhand", "rforearm", ("rwrist", "rhand", "rfingers", "rthumb"), "rwrist", None,
     ("rhandrz", "rhandrx")),
    ("lthigh", "pelvis", ("lfemur",), "lfemur", "ltibia", ("x", "y", "z")),
    ("lcalf", "lthigh", ("ltibia",), "ltibia", "lfoot", ("ltibiarx", "bone")),
    ("lfoot", "lcalf", ("lfoot", "ltoes"), "lfoot", None, ("lfootrz", "lfootrx")),
    ("rthigh", "pelvis", ("rfemur",), "rfemur", "rtibia", ("x", "y", "z")),
    ("rcalf", "rthigh", ("rtibia",), "rtibia", "rfoot", ("rtibiarx", "bone")),
    ("rfoot", "rcalf", ("rfoot", "rtoes"), "rfoot", None, ("rfootrz", "rfootrx")),
)  # fmt: skip
SEGMENT_NAMES = tuple(s[0] for s in _SEGMENTS)
SEGMENT_BODIES = tuple(s[2] for s in _SEGMENTS)  # the body model's bodies of each segment
LEAF_SEGMENTS = tuple(s[0] for s in _SEGMENTS if s[4] is None)


@dataclass(frozen=True)
class TwistSkeleton:
    """Segments, joints and twist axes in the template (world) frame.

    Attributes:
        segment_names: (S,) names, parents first; segment_parent: (S,) index, -1 the root.
        joint_m: (S, 3) each segment's proximal joint centre [m] (the root's: the
            global rotations' centre).
        distal_m: (S, 3) the distal joint, or for a leaf the farthest point of its
            capsules from its joint [m].
        dof_axis: (D, 3) unit axes of the D = 39 rotations; dof_point_m: (D, 3) their
            points J [m]; dof_segment: (D,) the segment each rotation turns (with its
            descendants).
        affects: (S, 42) bool, state element k moves segment s (the set k(i) of [003 eq. 3],
            with the global elements).
        landmarks_m: (K, 3) template points reported as the tracker's joint positions
            [m]; landmark_segment: (K,) the segment carrying each.
        root_base: (3, 3) a fixed rotation of the root about its joint, applied before
            the three global rotations (identity: none). A tracker that folds each
            frame's global rotation into it (:meth:`rebased`) keeps the three angles
            small — a rotation relative to the last frame's orientation, free of the
            gimbal lock that fixed world-axis angles meet at ±90° of the middle axis.
    """

    segment_names: tuple[str, ...]
    segment_parent: np.ndarray
    joint_m: np.ndarray
    distal_m: np.ndarray
    dof_axis: np.ndarray
    dof_point_m: np.ndarray
    dof_segment: np.ndarray
    affects: np.ndarray
    landmarks_m: np.ndarray
    landmark_segment: np.ndarray
    root_base: np.ndarray | None = None

    @property
    def n_state(self) -> int:
        return N_GLOBAL + len(self.dof_axis) - 3

    def segment(self, name: str) -> int:
        if name not in self.segment_names:
            raise ConfigError(
                f"unknown segment '{name}'; segments: {', '.join(self.segment_names)}"
            )
        return self.segment_names.index(name)

    def check_state(self, chi: np.ndarray) -> np.ndarray:
        """χ as a float (N, 42) array (a single (42,) state gives N = 1)."""
        chi = np.asarray(chi, dtype=float)
        chi2 = chi.reshape(-1, chi.shape[-1]) if chi.ndim else chi
        if chi.ndim not in (1, 2) or chi2.shape[1] != self.n_state:
            raise ConfigError(
                f"state must be ({self.n_state},) or (N, {self.n_state}), got {chi.shape}"
            )
        if not np.all(np.isfinite(chi2)):
            raise ConfigError("state has non-finite entries")
        return chi2

    def transforms(self, chi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rigid motions of every segment for states χ (N, 42) (or (42,)).

        Returns R (N, S, 3, 3) and p (N, S, 3) [m]: a template point x of segment s
        moves to R[n, s] x + p[n, s] [003 eq. 3].
        """
        chi = self.check_state(chi)
        n, S = len(chi), len(self.segment_names)
        angles = chi[:, 3:]  # (N, 39): 3 global rotations, then the joints
        D = angles.shape[1]
        Rd = axis_angle_matrices(np.tile(self.dof_axis, (n, 1)), angles.reshape(-1)).reshape(
            n, D, 3, 3
        )
        pd = self.dof_point_m[None] - np.einsum("ndij,dj->ndi", Rd, self.dof_point_m)  # (I-R)J
        R = np.zeros((n, S, 3, 3))
        p = np.zeros((n, S, 3))
        for s in range(S):
            parent = self.segment_parent[s]
            if parent < 0:
                Rs, ps = np.broadcast_to(np.eye(3), (n, 3, 3)), chi[:, :3]  # T_G's translation
            else:
                Rs, ps = R[:, parent], p[:, parent]
            for d in np.flatnonzero(self.dof_segment == s):  # this joint's twists in order
                ps = ps + np.einsum("nij,nj->ni", Rs, pd[:, d])
                Rs = Rs @ Rd[:, d]
            if s == 0 and self.root_base is not None:  # the base, about the root joint
                J = self.dof_point_m[0]
                ps = ps + np.einsum("nij,j->ni", Rs, J - self.root_base @ J)
                Rs = Rs @ self.root_base
            R[:, s], p[:, s] = Rs, ps
        return R, p

    def global_rotation(self, chi: np.ndarray) -> np.ndarray:
        """(3, 3) the rotation of the three global angles of one state χ (42,), without
        the base: R_x(χ_3) R_y(χ_4) R_z(χ_5) about the world axes."""
        chi = self.check_state(chi)[0]
        Rd = axis_angle_matrices(self.dof_axis[:3], chi[3:6])
        return Rd[0] @ Rd[1] @ Rd[2]

    def rebased(self, chi: np.ndarray) -> TwistSkeleton:
        """The skeleton whose root base holds the global rotation of χ (42,): its
        transforms at χ with the three global angles zeroed equal this one's at χ."""
        base = np.eye(3) if self.root_base is None else self.root_base
        return replace(self, root_base=self.global_rotation(chi) @ base)

    def landmarks(self, chi: np.ndarray) -> np.ndarray:
        """(K, 3) world positions [m] of the landmarks for one state χ (42,)."""
        R, p = self.transforms(chi)
        s = self.landmark_segment
        return np.einsum("kij,kj->ki", R[0, s], self.landmarks_m) + p[0, s]


def skeleton_from_body(
    model: BodyModel, q: np.ndarray, landmark_bodies: tuple[str, ...] = ()
) -> tuple[TwistSkeleton, np.ndarray]:
    """The 15-segment skeleton of the body model posed at q (nq,).

    landmark_bodies: bodies whose origins at q become the reported landmarks.
    Returns the skeleton and (C,) the segment of each of the model's capsules.
    """
    pos, rot = model.forward(q)
    ends, _ = model.capsules_world(q)
    names = tuple(s[0] for s in _SEGMENTS)
    body_segment = np.full(len(model.body_names), -1)
    for i, spec in enumerate(_SEGMENTS):
        for b in spec[2]:
            body_segment[model.body(b)] = i
    if np.any(body_segment < 0):
        missing = [model.body_names[b] for b in np.flatnonzero(body_segment < 0)]
        raise ConfigError(f"skeleton_from_body: bodies {missing} belong to no segment")
    capsule_segment = body_segment[model.capsule_body]
    parent = np.array([-1 if s[1] is None else names.index(s[1]) for s in _SEGMENTS])
    joint = np.array([pos[model.body(s[3])] for s in _SEGMENTS])
    distal = np.zeros_like(joint)
    for i, spec in enumerate(_SEGMENTS):
        if spec[4] is not None:
            distal[i] = pos[model.body(spec[4])]
        else:
            pts = ends[capsule_segment == i].reshape(-1, 3)
            distal[i] = pts[np.argmax(np.linalg.norm(pts - joint[i], axis=1))]
    axes, points, owner = [np.eye(3)[k] for k in range(3)], [joint[0]] * 3, [0, 0, 0]
    for i, spec in enumerate(_SEGMENTS):
        b = model.body(spec[3])
        for a in spec[5]:
            if a in ("x", "y", "z"):
                w = rot[b][:, "xyz".index(a)]
            elif a == "bone":
                w = distal[i] - joint[i]
            else:
                j = model.joint(a)
                w = rot[model.joint_body[j]] @ model.joint_axis[j]
            axes.append(w / np.linalg.norm(w))
            points.append(joint[i])
            owner.append(i)
    dof_segment = np.array(owner)
    S = len(names)
    ancestors = [[s] for s in range(S)]
    for s in range(S):
        while parent[ancestors[s][-1]] >= 0:
            ancestors[s].append(parent[ancestors[s][-1]])
    affects = np.zeros((S, N_GLOBAL + len(axes) - 3), dtype=bool)
    affects[:, :N_GLOBAL] = True
    for d in range(3, len(axes)):
        for s in range(S):
            affects[s, 3 + d] = dof_segment[d] in ancestors[s]
    landmarks = np.array([pos[model.body(b)] for b in landmark_bodies]).reshape(-1, 3)
    landmark_segment = np.array([body_segment[model.body(b)] for b in landmark_bodies], int)
    skeleton = TwistSkeleton(
        names, parent, joint, distal, np.array(axes), np.array(points), dof_segment,
        affects, landmarks, landmark_segment,
    )  # fmt: skip
    return skeleton, capsule_segment
