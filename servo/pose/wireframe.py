"""Wire-frame object models for edge-based tracking [004 §5.3].

A model is a set of straight edges between polygonal faces (boxes, ViSP
``.cao`` polyhedra) and of cylinders (rims as circles, and the two contour
generators, the limb lines, that depend on the viewpoint). All in the object
frame [m]. :meth:`Wireframe.visible_samples` gives, for a camera pose, the 3-D
points along every visible edge with their edge tangent; the tracker projects
them and searches along the image normal.

Visibility: a face is visible when the angle between its outward normal and
the direction to the camera is below ``max_face_angle`` (ViSP uses 70-80°);
edges of faces seen grazing are not tracked (see
:meth:`Wireframe.visible_edges`). Models are assumed convex, so no other
self-occlusion test is needed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from servo.errors import ModelError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, transform_points
from servo.objects import ObjectModel
from servo.pose.edge_samples import EdgeSamples, cylinder_samples, straight_samples
from servo.pose.print_lines import box_print_lines

# the nearest a model point is tracked to the camera plane [m]: the renders' near plane
NEAR_M = 0.01


@dataclass(frozen=True)
class Cylinder:
    """A cylinder of ``radius`` [m] about the object z axis, from z0 to z1 [m]."""

    radius: float
    z0: float
    z1: float


def _face_normal(points: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of a planar polygon (K, 3) by Newell's method (counter-clockwise -> +)."""
    nxt = np.roll(points, -1, axis=0)
    n = np.array(
        [
            np.sum((points[:, 1] - nxt[:, 1]) * (points[:, 2] + nxt[:, 2])),
            np.sum((points[:, 2] - nxt[:, 2]) * (points[:, 0] + nxt[:, 0])),
            np.sum((points[:, 0] - nxt[:, 0]) * (points[:, 1] + nxt[:, 1])),
        ]
    )
    norm = np.linalg.norm(n)
    if norm < 1e-12:
        raise ModelError(f"degenerate face with points {points.tolist()}")
    return n / norm


class Wireframe:
    """Edges and faces of a convex object model.

    Args:
        vertices: (V, 3) [m] polyhedron vertices.
        faces: polygons as vertex index lists, counter-clockwise seen from
            outside (ViSP's ``.cao`` convention), so their normals point out.
        cylinders: cylinders whose rims and limbs are edges too.
        name: model name (for messages).
        print_lines: (K, 2, 3) [m] printed straight lines on the faces (start and end
            point each, :mod:`servo.pose.print_lines`), tracked while their face is
            visible; print_faces (K,) the index of the face each lies on.
        check_outward: raise when a face's normal points towards the vertices' centre
            (a convex model listed clockwise); False for a model of several parts.
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: list[list[int]],
        cylinders: tuple[Cylinder, ...] = (),
        name: str = "model",
        print_lines: np.ndarray | None = None,
        print_faces: np.ndarray | None = None,
        check_outward: bool = True,
    ) -> None:
        self.name = name
        self.vertices = np.asarray(vertices, dtype=float).reshape(-1, 3)
        n_v = len(self.vertices)
        for f in faces:
            if len(f) < 3 or min(f) < 0 or max(f) >= n_v:
                raise ModelError(f"{name}: face {f} needs >= 3 vertex indices in [0, {n_v})")
        self.faces = [list(map(int, f)) for f in faces]
        self.face_normals = np.array([_face_normal(self.vertices[f]) for f in self.faces])
        self.face_points = np.array([self.vertices[f].mean(axis=0) for f in self.faces])
        self.cylinders = tuple(cylinders)
        if len(self.faces) and check_outward:  # about the centre: a convex model's test
            centre = self.vertices.mean(axis=0)
            outward = np.einsum("ij,ij->i", self.face_normals, self.face_points - centre)
            if np.any(outward <= 0):
                bad = [self.faces[i] for i in np.flatnonzero(outward <= 0)]
                raise ModelError(
                    f"{name}: faces {bad} point inwards; list face vertices "
                    "counter-clockwise seen from outside"
                )
        edges: dict[tuple[int, int], list[int]] = {}
        for fi, f in enumerate(self.faces):
            for a, b in zip(f, f[1:] + f[:1], strict=True):
                edges.setdefault((min(a, b), max(a, b)), []).append(fi)
        self.edges = np.array(list(edges), dtype=int).reshape(-1, 2)  # (E, 2) vertex indices
        self.edge_faces = [faces_ for faces_ in edges.values()]
        # the same as arrays: faces of each edge (E, K) padded with -1; the polygons'
        # corners (vertex, next vertex, face) and each face's first corner
        k = max((len(fs) for fs in self.edge_faces), default=1)
        self._edge_faces = np.full((len(self.edge_faces), k), -1, dtype=int)
        for i, fs in enumerate(self.edge_faces):
            self._edge_faces[i, : len(fs)] = fs
        self._corner = np.array([i for f in self.faces for i in f], dtype=int)
        self._corner_next = np.array([i for f in self.faces for i in f[1:] + f[:1]], dtype=int)
        self._corner_face = np.repeat(np.arange(len(self.faces)), [len(f) for f in self.faces])
        self._face_start = np.cumsum([0] + [len(f) for f in self.faces[:-1]]).astype(int)
        self.print_lines = np.zeros((0, 2, 3)) if print_lines is None else np.asarray(print_lines)
        self.print_lines = self.print_lines.astype(float).reshape(-1, 2, 3)
        self.print_faces = np.zeros(0, int) if print_faces is None else np.asarray(print_faces)
        self.print_faces = self.print_faces.astype(int).reshape(-1)
        if len(self.print_faces) != len(self.print_lines) or np.any(
            (self.print_faces < 0) | (self.print_faces >= len(self.faces))
        ):
            raise ModelError(
                f"{name}: need one face index in [0, {len(self.faces)}) per printed line, got "
                f"{len(self.print_faces)} for {len(self.print_lines)} lines"
            )
        # edge_id of the first printed line (straight edges, then 4 per cylinder)
        self.first_print_id = len(self.edges) + 4 * len(self.cylinders)

    @cached_property
    def symmetries(self) -> np.ndarray:
        """(K, 3, 3) the half-turns about the object axes (and the identity, first) that map
        the model's vertices onto themselves: the turns of a box its edges cannot tell
        apart (its print can)."""
        turns = [
            np.diag(d).astype(float) for d in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1))
        ]
        if not len(self.vertices) or self.cylinders:
            return np.array(turns[:1])
        V = self.vertices
        keep = []
        for R in turns:
            moved = V @ R.T
            gaps = np.linalg.norm(moved[:, None] - V[None], axis=2).min(axis=1)
            if np.all(gaps < 1e-9 + 1e-6 * float(np.ptp(V))):
                keep.append(R)
        return np.array(keep)

    @property
    def spin_free(self) -> bool:
        """True when the model is only cylinders (all about the object z axis): its edges
        look the same after any turn about z, so the image cannot tell that spin."""
        return bool(self.cylinders) and not len(self.faces)

    def face_angles(self, c_obj: np.ndarray) -> np.ndarray:
        """(F,) [rad] angle between each face's outward normal and the direction to the camera."""
        if not len(self.faces):
            return np.zeros(0)
        to_cam = c_obj - self.face_points
        cos = np.einsum("ij,ij->i", self.face_normals, to_cam) / np.linalg.norm(to_cam, axis=1)
        return np.arccos(np.clip(cos, -1.0, 1.0))

    def visible_faces(
        self,
        c_obj: np.ndarray,
        max_face_angle: float,
        face_width_px: np.ndarray | None = None,
        min_face_width_px: float | np.ndarray = 4.0,
    ) -> np.ndarray:
        """(F,) bool: the faces seen at less than ``max_face_angle`` from the camera at
        ``c_obj`` (3,) [m, object frame] and, where ``face_width_px`` (F,) is given, at
        least ``min_face_width_px`` (a number, or one per face (F,)) wide in the image."""
        angles = self.face_angles(c_obj)
        return self._visible(angles, max_face_angle, face_width_px, min_face_width_px)

    @staticmethod
    def _visible(angles, max_face_angle, face_width_px, min_face_width_px) -> np.ndarray:
        """:meth:`visible_faces` from the faces' angles (F,) [rad] to the camera."""
        visible = angles < max_face_angle
        if face_width_px is not None:
            visible &= face_width_px >= min_face_width_px
        return visible

    def visible_edges(
        self,
        c_obj: np.ndarray,
        max_face_angle: float,
        face_width_px: np.ndarray | None = None,
        min_face_width_px: float | np.ndarray = 4.0,
    ) -> np.ndarray:
        """(E,) bool: straight edges to track.

        A face is visible as :meth:`visible_faces` says. A face turned towards
        the camera but not visible is grazing. An edge is tracked when one of its
        faces is visible and none is grazing: a grazing face's two edges, the
        crease and the outline, project within a few pixels of each other and
        either could take the other's image edge (a box seen face-on then locks
        onto a wrong turn). Edges next to a face turned away are outline edges and
        are kept.
        """
        angles = self.face_angles(c_obj)
        visible = self._visible(angles, max_face_angle, face_width_px, min_face_width_px)
        return self._tracked_edges(angles, visible)

    def _tracked_edges(self, angles: np.ndarray, visible: np.ndarray) -> np.ndarray:
        """(E,) bool from the faces' angles (F,) [rad] and visibility (F,) bool."""
        grazing = (angles < math.pi / 2) & ~visible
        return self._any_face(visible) & ~self._any_face(grazing)

    def _any_face(self, per_face: np.ndarray) -> np.ndarray:
        """(E,) bool: any face of the edge has the flag of ``per_face`` (F,) bool."""
        if not len(self._edge_faces):
            return np.zeros(0, dtype=bool)
        padded = np.append(per_face, False)  # index -1: no face
        return padded[self._edge_faces].any(axis=1)

    def face_widths_px(self, uv: np.ndarray) -> np.ndarray:
        """(F,) image width [px] of each face, area over longest side, from vertex pixels (V, 2)."""
        if not len(self.faces):
            return np.zeros(0)
        p, q = uv[self._corner], uv[self._corner_next]
        cross = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        area = 0.5 * np.abs(np.bincount(self._corner_face, cross, minlength=len(self.faces)))
        side = np.hypot(q[:, 0] - p[:, 0], q[:, 1] - p[:, 1])
        longest = np.maximum.reduceat(side, self._face_start)
        return area / np.maximum(longest, 1e-9)

    def visible_samples(
        self,
        T_cam_obj: np.ndarray,
        camera: CameraModel,
        spacing_px: float,
        max_face_angle: float = math.radians(80.0),
        near_m: float = NEAR_M,
        min_face_width_px: float | np.ndarray = 4.0,
    ) -> EdgeSamples:
        """Points on the visible edges for a camera at ``T_cam_obj`` (4, 4).

        Points are spaced about ``spacing_px`` apart in the image (straight
        edges exactly, by inverting the perspective division along the edge;
        rims evenly in angle). Straight edges and printed lines are cut at the plane
        ``near_m`` in front of the camera (a held object's near corners lie within a few
        cm of the hand camera; the part of an edge beyond the plane is tracked); rims
        with a point nearer than ``near_m`` are skipped. ``min_face_width_px``: the
        narrowest a visible face may be in the image, a number or one per face (F,)
        (:meth:`visible_edges`).
        """
        c_obj = invert(T_cam_obj)[:3, 3]  # the camera centre in the object frame
        pts, tans, bends, ids, outl = [], [], [], [], []
        index = np.arange(len(self.edges))  # indices into self.edges of the tracked ones
        faces_visible = None
        if len(index):
            P = transform_points(T_cam_obj, self.vertices)
            # a face's width takes a vertex behind near_m at its placeholder pixel; the
            # edges through that vertex are cut at the plane below
            uv, in_front = camera.project_masked(P, near_m)
            widths = self.face_widths_px(uv)
            angles = self.face_angles(c_obj)
            faces_visible = self._visible(angles, max_face_angle, widths, min_face_width_px)
            index = index[self._tracked_edges(angles, faces_visible)]
            front_face = angles < math.pi / 2
            e = self.edges[index]
            index = index[in_front[e[:, 0]] | in_front[e[:, 1]]]
        if len(index):
            edges = self.edges[index]
            a, b = edges[:, 0], edges[:, 1]
            A, B, PA, PB = clip_to_near(self.vertices[a], self.vertices[b], P[a], P[b], near_m)
            p, d, edge_of = straight_samples(
                A, B, camera.project(PA), camera.project(PB), PA[:, 2], PB[:, 2], spacing_px
            )
            pts.append(p)
            tans.append(d)
            bends.append(np.zeros((len(edge_of), 3)))
            ids.append(index[edge_of])
            on_outline = self._any_face(~front_face)[index]  # a face beside it turns away
            outl.append(on_outline[edge_of])
        base = len(self.edges)
        for ci, cyl in enumerate(self.cylinders):
            parts = cylinder_samples(
                cyl, c_obj, T_cam_obj, camera, spacing_px, max_face_angle, near_m
            )
            for k, (p, tan, bend, o) in enumerate(parts):
                if len(p):
                    pts.append(p)
                    tans.append(tan)
                    bends.append(bend)
                    ids.append(np.full(len(p), base + 4 * ci + k))
                    outl.append(o)
        if len(self.print_lines) and faces_visible is not None:
            lines = np.flatnonzero(faces_visible[self.print_faces])
            A, B = self.print_lines[lines, 0], self.print_lines[lines, 1]
            PA, PB = transform_points(T_cam_obj, A), transform_points(T_cam_obj, B)
            front = (PA[:, 2] >= near_m) | (PB[:, 2] >= near_m)
            lines = lines[front]
            A, B, PA, PB = clip_to_near(A[front], B[front], PA[front], PB[front], near_m)
            if len(lines):
                p, d, line_of = straight_samples(
                    A, B, camera.project(PA), camera.project(PB), PA[:, 2], PB[:, 2], spacing_px
                )
                pts.append(p)
                tans.append(d)
                bends.append(np.zeros((len(line_of), 3)))
                ids.append(self.first_print_id + lines[line_of])
                outl.append(np.zeros(len(line_of), dtype=bool))
        if not pts:
            empty = np.zeros((0, 3))
            no_int, no_bool = np.zeros(0, dtype=int), np.zeros(0, dtype=bool)
            return EdgeSamples(empty, empty, empty, no_int, no_bool, faces_visible)
        return EdgeSamples(
            np.vstack(pts),
            np.vstack(tans),
            np.vstack(bends),
            np.concatenate(ids),
            np.concatenate(outl),
            faces_visible,
        )


def clip_to_near(A, B, PA, PB, near_m: float):
    """Segments A-B (K, 3) [m, object frame] whose ends lie at PA, PB (K, 3) in the
    camera frame, cut at the plane z = near_m [m]: the ends behind it moved onto it
    (A, B, PA, PB of the part in front; every segment must have an end in front)."""
    za, zb = PA[:, 2], PB[:, 2]
    dz = zb - za
    t = np.clip((near_m - za) / np.where(np.abs(dz) > 1e-12, dz, 1.0), 0.0, 1.0)[:, None]
    cut_a, cut_b = (za < near_m)[:, None], (zb < near_m)[:, None]
    A2, PA2 = np.where(cut_a, A + t * (B - A), A), np.where(cut_a, PA + t * (PB - PA), PA)
    B2, PB2 = np.where(cut_b, A + t * (B - A), B), np.where(cut_b, PA + t * (PB - PA), PB)
    return A2, B2, PA2, PB2


def box_wireframe(size: tuple[float, float, float], name: str = "box") -> Wireframe:
    """A box of full size (x, y, z) [m] centred on the origin: 8 vertices, 6 faces, 12 edges."""
    hx, hy, hz = np.asarray(size, dtype=float) / 2
    v = np.array(
        [[sx * hx, sy * hy, sz * hz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
    )
    # vertex index = 4 * (z > 0) + 2 * (y > 0) + (x > 0)
    faces = [
        [0, 2, 3, 1],  # z-
        [4, 5, 7, 6],  # z+
        [0, 1, 5, 4],  # y-
        [2, 6, 7, 3],  # y+
        [0, 4, 6, 2],  # x-
        [1, 3, 7, 5],  # x+
    ]
    return Wireframe(v, faces, name=name)


def wireframe_for(model: ObjectModel, print_lines: bool = False) -> Wireframe:
    """The wire-frame of a prop: a box's 12 edges, or a cylinder's rims and limbs.

    print_lines: a box gets the straight lines of its print too
    (:func:`servo.pose.print_lines.box_print_lines`, from its texture).
    """
    if model.shape == "box":
        box = box_wireframe(model.size, model.name)
        if not print_lines:
            return box
        segments, normals = box_print_lines(model.name)
        faces = np.argmax(normals @ box.face_normals.T, axis=1) if len(normals) else []
        return Wireframe(
            box.vertices, box.faces, name=model.name, print_lines=segments, print_faces=faces
        )
    if model.shape == "cylinder":
        r, h = model.size
        return Wireframe(np.zeros((0, 3)), [], (Cylinder(r, -h / 2, h / 2),), model.name)
    raise ModelError(f"{model.name}: no wire-frame for shape '{model.shape}'")
