"""An articulated body model of capsules: its kinematics and its silhouettes.

The tracker's own model of the person ([001 §5] adapts a generic model
to the actor; here the model's geometry is given): a tree of bodies, each
placed in its parent's frame by an offset and turned by its hinge joints
(axes through the body's origin), the root by a free 6-DOF joint; the
surface is a set of capsules (segments with a radius) fixed in the bodies.
Joint positions q follow the layout of humanoid_CMU's qpos: root position
[m] and quaternion (w, x, y, z), then the hinge angles [rad].

:meth:`BodyModel.silhouette` rasterises the model in a calibrated view with
OpenCV: each capsule's outline is its two end discs (radius scaled by
depth) joined by their outer tangents — the exact outline of a capsule seen
face-on, a close approximation otherwise — drawn as one convex polygon.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel

# The 15 joints the studio and the full-body trackers report, each named by the body whose
# origin it is (humanoid_CMU bodies: "lhumerus" is the left shoulder, "lradius" the left elbow).
JOINT_BODIES = (
    "root", "thorax", "head", "lhumerus", "lradius", "lwrist", "rhumerus", "rradius",
    "rwrist", "lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot",
)  # fmt: skip


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """R (3, 3) of a quaternion (w, x, y, z) (normalised here)."""
    return Rotation.from_quat(np.asarray(q, dtype=float), scalar_first=True).as_matrix()


def rotation_matrices(rotvecs: np.ndarray) -> np.ndarray:
    """Rotations (..., 3, 3) of rotation vectors (..., 3) [rad]."""
    w = np.asarray(rotvecs, dtype=float)
    if w.size == 0:
        return np.zeros((*w.shape[:-1], 3, 3))
    return Rotation.from_rotvec(w.reshape(-1, 3)).as_matrix().reshape(*w.shape[:-1], 3, 3)


def axis_angle_matrices(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations (J, 3, 3) by ``angles`` (J,) [rad] about the unit ``axes`` (J, 3)."""
    return rotation_matrices(np.asarray(axes, dtype=float) * np.asarray(angles, float)[:, None])


def closest_on_capsules(points: np.ndarray, ends: np.ndarray, radius: np.ndarray):
    """For points (M, 3): the nearest capsule (M,), the signed distance to its surface (M,)
    [m], the closest surface point (M, 3) [m] and the surface's unit normal there (M, 3)."""
    a, ab = ends[:, 0], ends[:, 1] - ends[:, 0]
    length_sq = np.maximum(np.einsum("cj,cj->c", ab, ab), 1e-12)
    # per coordinate (M, C) planes: contiguous, no stride-3 axis in the inner loops
    rel = [points[:, k : k + 1] - a[:, k] for k in range(3)]  # point minus each axis start
    t = np.clip((rel[0] * ab[:, 0] + rel[1] * ab[:, 1] + rel[2] * ab[:, 2]) / length_sq, 0, 1)
    perp = [rel[k] - t * ab[:, k] for k in range(3)]  # point minus its foot on each axis
    d_axis = np.sqrt(perp[0] ** 2 + perp[1] ** 2 + perp[2] ** 2)
    c = np.argmin(d_axis - radius, axis=1)
    m = np.arange(len(points))
    d = d_axis[m, c]
    f = a[c] + t[m, c][:, None] * ab[c]
    direction = np.stack([q[m, c] for q in perp], axis=1) / np.maximum(d, 1e-9)[:, None]
    return c, d - radius[c], f + radius[c][:, None] * direction, direction


@dataclass(frozen=True)
class BodyModel:
    """Kinematic tree and capsules (all arrays read-only by convention).

    Attributes:
        body_names: (B,) names; body 0 is the root (free joint).
        parent: (B,) parent index, -1 for the root.
        offset_pos: (B, 3) body origin in the parent frame [m].
        offset_rot: (B, 3, 3) body axes in the parent frame.
        joint_names: (J,) hinge names; joint_body (J,) their bodies;
            joint_axis (J, 3) unit axes in the body frame; joint_qadr (J,)
            index into q; joint_ref (J,) angle of the zero pose [rad].
        capsule_body: (C,) body of each capsule; capsule_ends: (C, 2, 3)
            segment ends in the body frame [m]; capsule_radius: (C,) [m].
        nq: length of q.
    """

    body_names: tuple[str, ...]
    parent: np.ndarray
    offset_pos: np.ndarray
    offset_rot: np.ndarray
    joint_names: tuple[str, ...]
    joint_body: np.ndarray
    joint_axis: np.ndarray
    joint_qadr: np.ndarray
    joint_ref: np.ndarray
    capsule_body: np.ndarray
    capsule_ends: np.ndarray
    capsule_radius: np.ndarray
    nq: int

    def __post_init__(self) -> None:
        B = len(self.body_names)
        if self.parent[0] != -1 or np.any(self.parent[1:] >= np.arange(1, B)):
            raise ConfigError("BodyModel: bodies must be ordered parents first, root first")
        if len(self.joint_names) != len(self.joint_body):
            raise ConfigError("BodyModel: one body per joint")

    def body(self, name: str) -> int:
        if name not in self.body_names:
            raise ConfigError(f"unknown body '{name}'; bodies: {', '.join(self.body_names)}")
        return self.body_names.index(name)

    def joint(self, name: str) -> int:
        if name not in self.joint_names:
            raise ConfigError(f"unknown joint '{name}'; joints: {', '.join(self.joint_names)}")
        return self.joint_names.index(name)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World positions (B, 3) [m] and rotations (B, 3, 3) of every body for q (nq,)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"BodyModel.forward: q must be finite ({self.nq},), got {q.shape}")
        B = len(self.body_names)
        pos, rot = np.zeros((B, 3)), np.zeros((B, 3, 3))
        pos[0], rot[0] = q[:3], quat_to_matrix(q[3:7])
        local = self.offset_rot.copy()
        turns = axis_angle_matrices(self.joint_axis, q[self.joint_qadr] - self.joint_ref)
        for j, b in enumerate(self.joint_body):  # a body's joints apply in order
            local[b] = local[b] @ turns[j]
        for b in range(1, B):
            p = self.parent[b]
            pos[b] = pos[p] + rot[p] @ self.offset_pos[b]
            rot[b] = rot[p] @ local[b]
        return pos, rot

    def capsules_world(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Capsule segment ends (C, 2, 3) [m] in the world, and radii (C,)."""
        pos, rot = self.forward(q)
        b = self.capsule_body
        ends = np.einsum("cij,ckj->cki", rot[b], self.capsule_ends) + pos[b][:, None, :]
        return ends, self.capsule_radius

    def silhouette(
        self,
        q: np.ndarray,
        camera: CameraModel,
        T_world_cam: np.ndarray,
        capsules: np.ndarray | None = None,
        world: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> np.ndarray:
        """(H, W) bool silhouette of the model (or of the ``capsules`` indices) in a view.

        world: capsules_world(q) computed once for several views.
        """
        ends, radius = world if world is not None else self.capsules_world(q)
        if capsules is not None:
            ends, radius = ends[capsules], radius[capsules]
        return rasterise_capsules(ends, radius, camera, T_world_cam)


ARC_POINTS = 8  # polygon vertices per half circle of a capsule's outline
NEAR_M = 0.05  # a capsule with an end nearer a camera than this [m] is skipped in that view
_HALF_TURN = np.linspace(0.0, np.pi, ARC_POINTS)


def rasterise_capsules(
    ends_world: np.ndarray, radius: np.ndarray, camera: CameraModel, T_world_cam: np.ndarray
) -> np.ndarray:
    """(H, W) bool: capsules (C, 2, 3) [m] with radii (C,) drawn in a calibrated view."""
    return rasterise_views(ends_world, radius, [camera], [T_world_cam])[0]


def rasterise_views(
    ends_world: np.ndarray, radius: np.ndarray, cameras: list[CameraModel], T_world_cams
) -> list[np.ndarray]:
    """(H, W) bool masks of capsules (C, 2, 3) [m] with radii (C,) in several views.

    Each capsule's outline is one convex polygon — the far half of each end
    disc (ARC_POINTS vertices each) joined by the tangents — filled by
    OpenCV with 1/16 px precision; capsules reaching behind a camera are
    skipped in that view. The polygons of all views are computed together.
    """
    V, C = len(cameras), len(ends_world)
    masks = [np.zeros((cam.height, cam.width), dtype=np.uint8) for cam in cameras]
    if C == 0:
        return [m.astype(bool) for m in masks]
    T = np.asarray(T_world_cams, dtype=float).reshape(V, 4, 4)
    X = np.asarray(ends_world, dtype=float).reshape(1, C * 2, 3) - T[:, None, :3, 3]
    P = np.einsum("vni,vij->vnj", X, T[:, :3, :3])  # (V, 2 C, 3) camera frames
    views = [cam.project_masked(P[k], near=NEAR_M) for k, cam in enumerate(cameras)]
    uv, front = zip(*views, strict=True)
    u, v = np.stack(uv).reshape(V, C, 2, 2).transpose(3, 0, 1, 2)
    ok = np.all(np.stack(front).reshape(V, C, 2), axis=2)  # (V, C) in front of the view
    zs = np.maximum(P[..., 2].reshape(V, C, 2), NEAR_M)
    fx = np.array([cam.fx for cam in cameras])[:, None, None]
    # cv2 also fills the pixels the outline touches: half a pixel in
    r_px = np.maximum(np.asarray(radius, float)[None, :, None] * fx / zs - 0.5, 0.3)
    phi = np.arctan2(v[..., 1] - v[..., 0], u[..., 1] - u[..., 0])  # (V, C)
    ang = np.concatenate(
        [phi[..., None] - np.pi / 2 + _HALF_TURN, phi[..., None] + np.pi / 2 + _HALF_TURN], -1
    )  # the far side of end b, then of end a: (V, C, 2 ARC_POINTS)
    end = np.repeat([1, 0], ARC_POINTS)
    cu = np.take(u, end, axis=2)
    cv = np.take(v, end, axis=2)
    cr = np.take(r_px, end, axis=2)
    poly = np.stack([cu + cr * np.cos(ang), cv + cr * np.sin(ang)], -1)
    fixed = np.rint(poly * 16)
    ok &= np.all(np.abs(fixed) < (1 << 24), axis=(2, 3))
    fixed = fixed.astype(np.int32)
    for view, k in zip(*np.nonzero(ok), strict=True):
        cv2.fillConvexPoly(masks[view], fixed[view, k], 1, cv2.LINE_8, 4)
    return [m.astype(bool) for m in masks]
