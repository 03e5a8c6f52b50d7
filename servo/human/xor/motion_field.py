"""The corrective motion field [001 §8–9]: texture refines the silhouette pose.

After silhouette fitting gives P'_sil,t+1, the model standing in that pose
and textured with the images of time t (at pose P_t) is rendered into every
view (servo.human.common.model_render) — a prediction of the person's appearance
at t+1. For every model vertex seen by a view (z-buffer test on the
ray-cast depth map, facing the camera) the optical flow from that rendered
image to the segmented input image of t+1 is measured by pyramidal
Lucas-Kanade (OpenCV; paper: four levels, a 20x20 window; here 4 levels and
21x21), kept when the backward flow returns within ``max_fb_px``. A vertex
with flows in >= ``min_views`` views (paper: three) gets its 3-D scene flow
by least squares over them (servo.human.common.registration.scene_flow); flows that
disagree with it by more than ``max_residual_px`` are dropped.

The goal positions (vertex + scene flow) then move the model level by level
[001 §9.1], each joint group from the vertices of its own segment (the bodies
that move rigidly with it): the root by Horn's absolute orientation with
translation [001 eqs. 6–8], the 3-DOF and 2-DOF joints by Horn's rotation about
the joint centre [001 eqs. 9–10] converted to the group's hinge angles, the
1-DOF joints (elbows, knees) by Horn's method on the points projected onto
the plane normal to the hinge. After a level is updated the next level's
vertices are recomputed by forward kinematics (their goals stay fixed).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.body import BodyModel, axis_angle_matrices
from servo.human.common.model_render import (
    ViewGeometry,
    cast_views,
    project,
    render_textured,
    visible_in,
)
from servo.human.common.registration import absolute_orientation, hinge_angle, scene_flow
from servo.human.xor.xor_fit import LEVELS, turned_quaternion


@dataclass(frozen=True)
class MotionFieldConfig:
    """Parameters of the corrective motion field.

    Attributes:
        vertex_spacing_m: distance between the model's surface vertices.
        lk_window_px, lk_levels: Lucas-Kanade window and pyramid levels.
        max_fb_px: forward-backward flow disagreement beyond which a flow is dropped.
        min_views: views with a flow a vertex needs for its scene flow.
        max_residual_px: reprojection disagreement of a flow with its vertex's scene flow.
        max_flow_m: scene flows longer than this are dropped.
        min_vertices: vertices a joint group needs to be corrected.
        max_rotation_rad, max_translation_m: the largest correction per group and frame.
    """

    vertex_spacing_m: float = 0.02
    lk_window_px: int = 21
    lk_levels: int = 3
    max_fb_px: float = 0.5
    min_views: int = 3
    max_residual_px: float = 1.0
    max_flow_m: float = 0.05
    min_vertices: int = 12
    max_rotation_rad: float = 0.15
    max_translation_m: float = 0.03

    def __post_init__(self) -> None:
        if self.vertex_spacing_m <= 0 or self.lk_window_px < 3 or self.lk_levels < 0:
            raise ConfigError(f"MotionFieldConfig: spacing > 0, window >= 3, levels >= 0: {self}")
        if self.min_views < 2 or self.min_vertices < 3:
            raise ConfigError(f"MotionFieldConfig: min_views >= 2, min_vertices >= 3: {self}")


@dataclass(frozen=True)
class SurfaceVertices:
    """Vertices on the model's capsules: body (N,), position (N, 3) [m] and unit normal (N, 3)
    in the body's frame."""

    body: np.ndarray
    local: np.ndarray
    normals: np.ndarray

    def world(self, model: BodyModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos, rot = model.forward(q)
        R = rot[self.body]
        return np.einsum("nij,nj->ni", R, self.local) + pos[self.body], np.einsum(
            "nij,nj->ni", R, self.normals
        )


def capsule_vertices(model: BodyModel, spacing_m: float) -> SurfaceVertices:
    """Rings of vertices about every capsule's axis and on its end caps, ``spacing_m`` apart."""
    bodies, points, normals = [], [], []
    for c, (a, b) in enumerate(model.capsule_ends):
        r = float(model.capsule_radius[c])
        axis = b - a
        length = float(np.linalg.norm(axis))
        e3 = axis / length if length > 1e-9 else np.array([0.0, 0.0, 1.0])
        e1 = np.cross(e3, [1.0, 0.0, 0.0] if abs(e3[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(e3, e1)
        n_around = max(6, int(np.ceil(2 * np.pi * r / spacing_m)))
        phi = 2 * np.pi * np.arange(n_around) / n_around
        ring = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2  # (n, 3) unit
        n_cap = max(1, int(np.ceil(0.5 * np.pi * r / spacing_m)))
        # polar angle from +e3 at end b: the cylinder at pi/2, caps beyond
        sets = []
        for s in np.linspace(0.0, 1.0, max(2, int(np.ceil(length / spacing_m)) + 1)):
            sets.append((a + s * axis, ring))
        for k in range(1, n_cap + 1):
            theta = 0.5 * np.pi * k / (n_cap + 1)
            for centre, sign in ((b, 1.0), (a, -1.0)):
                sets.append((centre, np.cos(theta) * ring + sign * np.sin(theta) * e3))
        for centre, sign in ((b, 1.0), (a, -1.0)):
            sets.append((centre, (sign * e3)[None, :]))
        for centre, dirs in sets:
            dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
            points.append(centre + r * dirs)
            normals.append(dirs)
            bodies.append(np.full(len(dirs), model.capsule_body[c]))
    return SurfaceVertices(np.concatenate(bodies), np.vstack(points), np.vstack(normals))


def _gray_u8(image: np.ndarray) -> np.ndarray:
    img = np.clip(np.asarray(image, np.float32), 0, 255).astype(np.uint8)
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img


class CorrectiveMotionField:
    """Correct a silhouette-fitted pose with the motion field of [001 §9].

    Args:
        model: the body model; cameras, T_world_cams: the calibrated views.
        config: parameters; levels: the joint hierarchy (as servo.human.xor.xor_fit.LEVELS).
    """

    def __init__(
        self,
        model: BodyModel,
        cameras: list[CameraModel],
        T_world_cams: list[np.ndarray],
        config: MotionFieldConfig | None = None,
        levels: tuple = LEVELS,
    ) -> None:
        if len(cameras) != len(T_world_cams) or not cameras:
            raise ConfigError("CorrectiveMotionField: one pose per camera, at least one camera")
        self.model, self.cameras = model, list(cameras)
        self.poses = [np.asarray(T, float) for T in T_world_cams]
        self.config = config or MotionFieldConfig()
        self.vertices = capsule_vertices(model, self.config.vertex_spacing_m)
        self.levels = [
            [("root",) if g == ("root",) else tuple(model.joint(n) for n in g) for g in level]
            for level in levels
        ]
        # the segment of each group: bodies whose nearest grouped ancestor is the group's body
        group_body = {0}
        for level in self.levels:
            for g in level:
                if g != ("root",):
                    group_body.add(int(model.joint_body[g[0]]))
        owner = np.zeros(len(model.body_names), dtype=int)
        for b in range(1, len(model.body_names)):
            owner[b] = b if b in group_body else owner[model.parent[b]]
        self.vertex_owner = owner[self.vertices.body]
        self.last_stats: dict = {}

    # -- the motion field -------------------------------------------------------------
    def scene_flow(
        self,
        q_sil: np.ndarray,
        q_prev: np.ndarray,
        images_prev,
        images,
        silhouettes,
        geometry_prev: list[ViewGeometry] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict]:
        """Vertex positions (N, 3) at q_sil and their corrective 3-D flow (N, 3) [m] (NaN where
        not measured), and statistics."""
        c, m = self.config, self.model
        geometry_prev = geometry_prev or cast_views(m, q_prev, self.cameras, self.poses)
        rendered, geometry = render_textured(
            m, q_sil, self.cameras, self.poses, q_prev, images_prev,
            geometry_source=geometry_prev,
        )  # fmt: skip
        X, n = self.vertices.world(m, q_sil)
        V, N = len(self.cameras), len(X)
        flows = np.full((V, N, 2), np.nan)
        lk = {
            "winSize": (c.lk_window_px, c.lk_window_px),
            "maxLevel": c.lk_levels,
            "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
        }
        for j, (cam, T, geo) in enumerate(zip(self.cameras, self.poses, geometry, strict=True)):
            vis, uv, _ = visible_in(X, n, cam, T, geo.depth)
            if not vis.any():
                continue
            sil = np.asarray(silhouettes[j], dtype=bool)
            target = _gray_u8(np.asarray(images[j]) * sil[..., None])
            source = _gray_u8(rendered[j])
            p0 = uv[vis].astype(np.float32).reshape(-1, 1, 2)
            p1, ok1, _ = cv2.calcOpticalFlowPyrLK(source, target, p0, None, **lk)
            p2, ok2, _ = cv2.calcOpticalFlowPyrLK(target, source, p1, None, **lk)
            good = (ok1[:, 0] == 1) & (ok2[:, 0] == 1)
            good &= np.linalg.norm((p2 - p0)[:, 0], axis=1) <= c.max_fb_px
            idx = np.flatnonzero(vis)[good]
            flows[j, idx] = (p1 - p0)[good, 0]
        valid = np.all(np.isfinite(flows), axis=2)
        cand = np.flatnonzero(valid.sum(axis=0) >= c.min_views)
        Xc, Fc, okc = X[cand], flows[:, cand], valid[:, cand]
        d, _ = scene_flow(Xc, Fc, self.cameras, self.poses, valid=okc)
        # drop the flows that disagree with their vertex's scene flow, then solve again
        solved = np.isfinite(d).all(axis=1)
        for j, (cam, T) in enumerate(zip(self.cameras, self.poses, strict=True)):
            ok = okc[j] & solved
            if ok.any():
                uv0 = project(Xc[ok], cam, T)[0]
                uv1 = project(Xc[ok] + d[ok], cam, T)[0]
                bad = np.linalg.norm(uv1 - uv0 - Fc[j, ok], axis=1) > c.max_residual_px
                okc[j, np.flatnonzero(ok)[bad]] = False
        d, used = scene_flow(Xc, Fc, self.cameras, self.poses, valid=okc)
        keep = (used >= c.min_views) & np.isfinite(d).all(axis=1)
        keep &= np.linalg.norm(np.nan_to_num(d), axis=1) <= c.max_flow_m
        flow3d = np.full((N, 3), np.nan)
        flow3d[cand[keep]] = d[keep]
        d = flow3d
        stats = {"vertices": N, "with_flow": int(keep.sum()), "flows": int(okc.sum())}
        return X, d, stats

    # -- the differential pose update ----------------------------------------------------
    def update_pose(self, q_sil: np.ndarray, goals: np.ndarray) -> tuple[np.ndarray, dict]:
        """The pose moved level by level towards the vertices' goal positions (N, 3) (NaN:
        no goal), and how many groups were corrected."""
        m, c = self.model, self.config
        q = np.array(q_sil, dtype=float)
        has_goal = np.isfinite(goals).all(axis=1)
        corrected = 0
        for level in self.levels:
            for g in level:  # one after the other: the spine's groups are a chain
                pos, rot = m.forward(q)
                body = 0 if g == ("root",) else int(m.joint_body[g[0]])
                sel = has_goal & (self.vertex_owner == body)
                if sel.sum() < c.min_vertices:
                    continue
                x1, x2 = self.vertices.world(m, q)[0][sel], goals[sel]
                if g == ("root",):
                    R, _ = absolute_orientation(x1, x2)
                    R = self._clip(R)
                    t = x2.mean(axis=0) - R @ x1.mean(axis=0)  # the centroids, for the kept R
                    q = self._apply(q, g, R, t, pos, rot)
                elif len(g) == 1:
                    axis_world = rot[body] @ m.joint_axis[g[0]]
                    angle = hinge_angle(x1 - pos[body], x2 - pos[body], axis_world)
                    limit = c.max_rotation_rad
                    q = self._apply(q, g, float(np.clip(angle, -limit, limit)), None, pos, rot)
                else:
                    o = pos[body]
                    R, _ = absolute_orientation(x1 - o, x2 - o, about_centroid=False)
                    q = self._apply(q, g, self._clip(R), None, pos, rot)
                corrected += 1
        return q, {"groups_corrected": corrected}

    def _clip(self, R: np.ndarray) -> np.ndarray:
        w = Rotation.from_matrix(R).as_rotvec()
        angle = float(np.linalg.norm(w))
        limit = self.config.max_rotation_rad
        return R if angle <= limit else Rotation.from_rotvec(w * limit / angle).as_matrix()

    def _apply(self, q, group, R, t, pos, rot) -> np.ndarray:
        m = self.model
        q = q.copy()
        if group == ("root",):
            t = np.asarray(t, float)
            # x -> R x + t moves the root origin p to R p + t and turns its axes by R
            new_p = R @ q[:3] + t
            step = new_p - q[:3]
            norm = float(np.linalg.norm(step))
            if norm > self.config.max_translation_m:
                step *= self.config.max_translation_m / norm
            q[:3] += step
            q[3:7] = turned_quaternion(q[3:7], Rotation.from_matrix(R).as_rotvec())
            return q
        if len(group) == 1:
            q[m.joint_qadr[group[0]]] += float(R)
            return q
        body = int(m.joint_body[group[0]])
        parent = m.parent[body]
        local_target = rot[parent].T @ R @ rot[body]
        joints = np.flatnonzero(m.joint_body == body)  # every hinge of the body, in order
        free = [int(np.flatnonzero(joints == j)[0]) for j in group]
        angles = q[m.joint_qadr[joints]] - m.joint_ref[joints]

        def local(a):
            L = m.offset_rot[body].copy()
            for T in axis_angle_matrices(m.joint_axis[joints], a):
                L = L @ T
            return L

        for _ in range(4):  # Gauss-Newton on the rotation vector of the remaining turn
            r = Rotation.from_matrix(local(angles).T @ local_target).as_rotvec()
            J = np.zeros((3, len(free)))
            for k, f in enumerate(free):
                a = angles.copy()
                a[f] += 1e-6
                J[:, k] = (r - Rotation.from_matrix(local(a).T @ local_target).as_rotvec()) / 1e-6
            step = np.linalg.lstsq(J, r, rcond=None)[0]
            angles[free] += step
            if np.linalg.norm(step) < 1e-9:
                break
        q[m.joint_qadr[joints]] = angles + m.joint_ref[joints]
        return q

    def correct(
        self,
        q_sil: np.ndarray,
        q_prev: np.ndarray,
        images_prev,
        images,
        silhouettes,
        geometry_prev: list[ViewGeometry] | None = None,
    ) -> tuple[np.ndarray, dict]:
        """P_t+1 from P'_sil,t+1 (``q_sil``), the previous pose and images and this frame's
        images and silhouettes (in the cameras' order)."""
        t0 = time.perf_counter()
        for name, seq in (
            ("images_prev", images_prev),
            ("images", images),
            ("silhouettes", silhouettes),
        ):
            if len(seq) != len(self.cameras):
                raise ConfigError(
                    f"CorrectiveMotionField: {len(self.cameras)} {name} expected, got {len(seq)}"
                )
        X, d, stats = self.scene_flow(
            q_sil, q_prev, images_prev, images, silhouettes, geometry_prev
        )
        q, s2 = self.update_pose(q_sil, X + d)
        stats.update(s2, seconds=time.perf_counter() - t0)
        self.last_stats = stats
        return q, stats
