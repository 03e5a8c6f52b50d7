"""The 9-part, 22-DOF articulated human model of [000 §4.1], assembled from acquisitions.

Nine rigid parts — the torso (the base, head included) and the upper and
lower arms and legs — joined by eight joints: shoulders and hips with
3 DOF, elbows and knees with 1 (hinges); with the torso's 6-DOF motion,
22 DOF. The model data set is the coloured surface points of one reference
frame (time t0, the pose the joints were acquired in), each labelled with
its part, the eight joint centres and the four hinge axes at t0.

A pose is the 22-vector ``x`` ([000 §4.2]: the rotations R_i of the
parts at their joints and the torso's translation, identity and zero at
t0), in this order:

- ``x[0:3]`` torso translation [m] and ``x[3:6]`` torso rotation vector
  [rad] about the torso's centre at t0 (the mean of its CSPs);
- ``x[6:18]`` the rotation vectors [rad] of the left shoulder, right
  shoulder, left hip, right hip (the upper part's turn about its joint,
  in the torso's frame at t0), three each;
- ``x[18:22]`` the hinge angles [rad] of the left elbow, right elbow, left
  knee, right knee about their axes.

A point X of the left upper arm at t0 is at
R_t (J + R_s (X - J) - c) + c + T_t at the pose (J the shoulder, c the
torso's centre), its forearm's points turn first by the elbow's angle
about the hinge axis through the elbow: [000 §4.2]'s transformed
model CSP. :func:`assemble_model` labels a reference frame's CSPs from
the acquisitions of the joints one at a time ([000 §3.4]: the whole
limb, then its distal part); :func:`model_from_body` does it from a known
body model's geometry instead (to separate tracking from acquisition errors).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.human.sfs.csp import SurfacePoints

PARTS = (
    "torso",
    "left upper arm",
    "left lower arm",
    "right upper arm",
    "right lower arm",
    "left thigh",
    "left shin",
    "right thigh",
    "right shin",
)
TORSO = 0
UNASSIGNED = -1
JOINTS = ("lshoulder", "lelbow", "rshoulder", "relbow", "lhip", "lknee", "rhip", "rknee")
# limb i: (proximal joint, hinge joint, upper part, lower part); the 22-vector's slots
LIMBS = (
    ("lshoulder", "lelbow", 1, 2),
    ("rshoulder", "relbow", 3, 4),
    ("lhip", "lknee", 5, 6),
    ("rhip", "rknee", 7, 8),
)
N_DOF = 22
ALL_LIMBS = tuple(range(len(LIMBS)))


def limb_slice(i: int) -> np.ndarray:
    """Indices into the 22-vector of limb i's 4 DOF: its 3-DOF joint and its hinge."""
    return np.array([6 + 3 * i, 7 + 3 * i, 8 + 3 * i, 18 + i])


def _rt(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _about(R: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The rigid motion (4, 4) turning by R about ``point`` (3,)."""
    return _rt(R, point - R @ point)


@dataclass
class ArticulatedModel:
    """Model data set of [000 §4.2].

    Attributes:
        csp: the reference frame's CSPs (N points, colours, the views that saw them).
        part: (N,) each CSP's index into PARTS, or UNASSIGNED (left out of tracking).
        joints: (8, 3) joint centres [m] at t0, in JOINTS order (world frame).
        hinge_axes: (4, 3) unit axes of the left/right elbow and left/right knee at t0,
            oriented so that a positive angle bends the joint as the acquisition did.
    """

    csp: SurfacePoints
    part: np.ndarray
    joints: np.ndarray
    hinge_axes: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.csp.points)
        self.part = np.asarray(self.part, dtype=int)
        self.joints = np.asarray(self.joints, dtype=float)
        self.hinge_axes = np.asarray(self.hinge_axes, dtype=float)
        if self.part.shape != (n,) or self.part.min(initial=0) < UNASSIGNED:
            raise ConfigError(f"ArticulatedModel.part: ({n},) labels >= -1, got {self.part.shape}")
        if self.part.max(initial=0) >= len(PARTS):
            raise ConfigError(f"ArticulatedModel.part: labels in -1..{len(PARTS) - 1}")
        if self.joints.shape != (8, 3) or not np.all(np.isfinite(self.joints)):
            raise ConfigError(f"ArticulatedModel.joints: finite (8, 3), got {self.joints.shape}")
        norms = np.linalg.norm(self.hinge_axes, axis=1) if self.hinge_axes.ndim == 2 else None
        if self.hinge_axes.shape != (4, 3) or not np.allclose(norms, 1.0, atol=1e-6):
            raise ConfigError("ArticulatedModel.hinge_axes: (4, 3) unit vectors")
        missing = [PARTS[p] for p in range(len(PARTS)) if not np.any(self.part == p)]
        if missing:
            raise ConfigError(f"ArticulatedModel: no CSPs on {', '.join(missing)}")
        self.torso_centre = self.csp.points[self.part == TORSO].mean(axis=0)
        self._proximal = [self.joints[JOINTS.index(j)] for j, *_ in LIMBS]
        self._hinge = [self.joints[JOINTS.index(j)] for _, j, *_ in LIMBS]

    # ------------------------------------------------------------ kinematics
    def part_transforms(self, x: np.ndarray, limbs=ALL_LIMBS) -> np.ndarray:
        """(9, 4, 4) rigid motions from t0 to the pose x (22,) of each part (world frame);
        only the torso's and those of ``limbs`` (indices into LIMBS) are filled in."""
        x = np.asarray(x, dtype=float)
        if x.shape != (N_DOF,) or not np.all(np.isfinite(x)):
            raise ConfigError(f"articulated pose: finite ({N_DOF},), got {x.shape}")
        T = np.empty((len(PARTS), 4, 4))
        torso = _about(so3_exp(x[3:6]), self.torso_centre)
        torso[:3, 3] += x[:3]
        T[TORSO] = torso
        for i in limbs:
            _, _, upper, lower = LIMBS[i]
            T[upper] = torso @ _about(so3_exp(x[6 + 3 * i : 9 + 3 * i]), self._proximal[i])
            T[lower] = T[upper] @ _about(so3_exp(self.hinge_axes[i] * x[18 + i]), self._hinge[i])
        return T

    def points_at(self, x: np.ndarray, parts: np.ndarray | None = None) -> np.ndarray:
        """(M, 3) the model CSPs of ``parts`` (all assigned when None) moved to pose x."""
        if parts is None:
            sel, limbs = self.part >= 0, ALL_LIMBS
        else:
            sel = np.isin(self.part, parts)
            limbs = [i for i, (_, _, up, low) in enumerate(LIMBS) if up in parts or low in parts]
        T = self.part_transforms(x, limbs)
        P, lab = self.csp.points[sel], self.part[sel]
        return np.einsum("nij,nj->ni", T[lab, :3, :3], P) + T[lab, :3, 3]

    def joints_at(self, x: np.ndarray) -> np.ndarray:
        """(8, 3) the joint centres [m] at pose x, in JOINTS order."""
        T = self.part_transforms(x)
        parent = {"lshoulder": TORSO, "rshoulder": TORSO, "lhip": TORSO, "rhip": TORSO}
        for _, j_hinge, upper, _ in LIMBS:
            parent[j_hinge] = upper
        return np.array([T[parent[j], :3, :3] @ p + T[parent[j], :3, 3]
                         for j, p in zip(JOINTS, self.joints, strict=True)])  # fmt: skip

    # ------------------------------------------------------------ storage
    def save(self, path: str | Path) -> None:
        c = self.csp
        bi = np.full(len(c.points), -1) if c.boundary_index is None else c.boundary_index
        np.savez(path, points=c.points, colours=c.colours, variance=c.variance,
                 source_view=c.source_view, seen=c.seen, boundary_index=bi, part=self.part,
                 joints=self.joints, hinge_axes=self.hinge_axes)  # fmt: skip

    @classmethod
    def load(cls, path: str | Path) -> ArticulatedModel:
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"articulated model file {path} does not exist")
        try:
            d = np.load(path)
            csp = SurfacePoints(d["points"], d["colours"], d["variance"], d["source_view"],
                                d["seen"], d["boundary_index"])  # fmt: skip
            return cls(csp, d["part"], d["joints"], d["hinge_axes"])
        except (KeyError, ValueError, OSError) as e:
            raise ConfigError(f"articulated model file {path} is malformed: {e}") from e


@dataclass(frozen=True)
class Acquisition:
    """One joint's acquisition [000 §3.4]: frame 0's CSP positions (N, 3) with their
    articulated-SFS labels (N,) (1: the moving part, 0: the rest, -1: neither), the joint
    (3,) and, for a hinge, its unit axis (3,) and the moving part's final rotation vector
    relative to the rest (3,) (which way it bent)."""

    points: np.ndarray
    labels: np.ndarray
    joint: np.ndarray
    axis: np.ndarray | None = None
    bend_rotvec: np.ndarray | None = None


def _transfer(reference: np.ndarray, acq: Acquisition, radius_m: float) -> np.ndarray:
    """(N,) the acquisition's label of the nearest of its CSPs within radius_m (-1: none)."""
    d, i = cKDTree(acq.points).query(reference, distance_upper_bound=radius_m)
    found = np.isfinite(d)
    out = np.full(len(reference), -1)
    out[found] = np.asarray(acq.labels)[i[found]]
    return out


def assemble_model(
    reference: SurfacePoints,
    acquisitions: dict[str, Acquisition],
    radius_m: float = 0.02,
    fill_radius_m: float = 0.06,
    fill_k: int = 8,
) -> ArticulatedModel:
    """The articulated model from the eight joints' acquisitions in the reference pose.

    Each reference CSP takes, from every acquisition, the label of the nearest of that
    acquisition's frame-0 CSPs within ``radius_m``. A limb's CSPs are those on the moving
    part of its proximal joint's acquisition (the whole limb); of those, the ones on the
    moving part of its hinge's acquisition are its lower part, those on the rest there its
    upper part. The torso's are those on
    the rest in all four whole-limb acquisitions. A CSP claimed by two limbs or left
    unlabelled (a "neither" somewhere) takes the majority part of its ``fill_k`` nearest
    labelled CSPs within ``fill_radius_m`` when at least 3 are (the spatial coherency of
    [000 §3.2]), else stays UNASSIGNED.
    """
    missing = [j for j in JOINTS if j not in acquisitions]
    if missing:
        raise ConfigError(f"assemble_model: no acquisition of {', '.join(missing)}")
    P = np.asarray(reference.points, float)
    lab = {j: _transfer(P, acquisitions[j], radius_m) for j in JOINTS}
    part = np.full(len(P), UNASSIGNED)
    claims = np.zeros(len(P), int)
    for j_prox, j_hinge, upper, lower in LIMBS:
        on_limb = lab[j_prox] == 1
        claims += on_limb
        hinge = lab[j_hinge][on_limb]
        part[on_limb] = np.select([hinge == 1, hinge == 0], [lower, upper], UNASSIGNED)
    rest = np.all([lab[j] == 0 for j, *_ in LIMBS], axis=0)
    part[rest & (claims == 0)] = TORSO
    part[claims > 1] = UNASSIGNED
    known = part >= 0
    if known.sum() >= fill_k and (~known).any():
        d, idx = cKDTree(P[known]).query(P[~known], k=fill_k, distance_upper_bound=fill_radius_m)
        votes = np.where(np.isfinite(d), part[known][np.minimum(idx, known.sum() - 1)], -1)
        fill = np.full(len(votes), UNASSIGNED)
        for r, v in enumerate(votes):
            v = v[v >= 0]
            if len(v) >= 3:
                fill[r] = np.bincount(v).argmax()
        part[~known] = fill
    joints = np.array([acquisitions[j].joint for j in JOINTS], float)
    axes = []
    for _, j_hinge, _, _ in LIMBS:
        a = acquisitions[j_hinge]
        if a.axis is None:
            raise ConfigError(f"assemble_model: the {j_hinge} acquisition has no hinge axis")
        axis = np.asarray(a.axis, float) / np.linalg.norm(a.axis)
        if a.bend_rotvec is not None and float(np.dot(axis, a.bend_rotvec)) < 0:
            axis = -axis
        axes.append(axis)
    return ArticulatedModel(reference, part, joints, np.array(axes))


# body-model bodies of each part (humanoid_CMU's names) and of each joint
BODY_PARTS = {
    1: ("lhumerus",),
    2: ("lradius", "lwrist", "lhand", "lfingers", "lthumb"),
    3: ("rhumerus",),
    4: ("rradius", "rwrist", "rhand", "rfingers", "rthumb"),
    5: ("lfemur",),
    6: ("ltibia", "lfoot", "ltoes"),
    7: ("rfemur",),
    8: ("rtibia", "rfoot", "rtoes"),
}
JOINT_BODY = {"lshoulder": "lhumerus", "lelbow": "lradius", "rshoulder": "rhumerus",
              "relbow": "rradius", "lhip": "lfemur", "lknee": "ltibia", "rhip": "rfemur",
              "rknee": "rtibia"}  # fmt: skip
JOINT_NAMES = tuple(JOINT_BODY[j] for j in JOINTS)  # JOINTS by body, as HumanPose names them
HINGE_JOINT = {"lelbow": "lradiusrx", "relbow": "rradiusrx", "lknee": "ltibiarx",
               "rknee": "rtibiarx"}  # fmt: skip


def model_from_body(reference: SurfacePoints, body, q0: np.ndarray) -> ArticulatedModel:
    """The articulated model with the kinematics of a known BodyModel at pose q0: the joint
    centres are its bodies' origins, the hinge axes its elbow and knee hinges', each CSP
    labelled by the part of its nearest capsule ([000]'s model with the joints known)."""
    from servo.human.common.body import closest_on_capsules

    pos, rot = body.forward(np.asarray(q0, float))
    ends, radius = body.capsules_world(q0)
    nearest, *_ = closest_on_capsules(np.asarray(reference.points, float), ends, radius)
    owner = body.capsule_body[nearest]
    part = np.full(len(owner), TORSO)
    for p, names in BODY_PARTS.items():
        ids = [body.body(n) for n in names if n in body.body_names]
        part[np.isin(owner, ids)] = p
    joints = np.array([pos[body.body(JOINT_BODY[j])] for j in JOINTS])
    axes = []
    for _, j_hinge, _, _ in LIMBS:
        h = body.joint(HINGE_JOINT[j_hinge])
        axes.append(rot[body.joint_body[h]] @ body.joint_axis[h])
    return ArticulatedModel(reference, part, joints, np.array(axes))
