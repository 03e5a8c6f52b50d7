"""Sample points along a wire-frame's edges, evenly spaced in the image [004 §5.3].

:meth:`servo.pose.wireframe.Wireframe.visible_samples` places them: along straight
segments (a polyhedron's edges, printed lines, a cylinder's limbs) the image parameter
is mapped back through the perspective division so that the points are evenly spaced
in the image; along a cylinder's rims evenly in angle, as many as the rim's image
perimeter holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import transform_points

if TYPE_CHECKING:
    from servo.pose.wireframe import Cylinder


@dataclass(frozen=True)
class EdgeSamples:
    """Points along the visible model edges, in the object frame.

    Attributes:
        points_obj: (N, 3) [m] points on the edges.
        tangents_obj: (N, 3) unit edge directions at the points.
        bends_obj: (N, 3) [1/m] the second derivative of the edge point with
            respect to arc length (zero on straight edges; on a rim of radius
            r, -radial / r): what the tracker needs to follow a curved edge.
        edge_id: (N,) index of the edge each point samples (for drawing and tests).
        outline: (N,) bool, the point is on the object's outline (a face or
            surface beside it turns away from the camera) rather than on a
            crease between two visible faces, which printed texture can mimic.
        faces_visible: (F,) bool, the faces visible from this pose
            (:meth:`Wireframe.visible_faces`); None for a model without faces.
    """

    points_obj: np.ndarray
    tangents_obj: np.ndarray
    bends_obj: np.ndarray
    edge_id: np.ndarray
    outline: np.ndarray
    faces_visible: np.ndarray | None = None


def straight_samples(A, B, uv_a, uv_b, z_a, z_b, spacing_px: float):
    """Points along 3-D segments A-B (K, 3) evenly spaced in the image, about spacing_px
    apart (exact under perspective: the image parameter mapped back through the depths
    z_a, z_b (K,) of the ends at pixels uv_a, uv_b (K, 2)): points (N, 3), unit
    directions (N, 3) and the segment of each point (N,)."""
    counts = (np.linalg.norm(uv_b - uv_a, axis=1) / spacing_px).astype(int)
    seg_of = np.repeat(np.arange(len(A)), counts)
    start = np.cumsum(counts) - counts
    k = np.arange(len(seg_of)) - start[seg_of]
    s_img = (k + 0.5) / counts[seg_of]  # image parameter, evenly spaced
    z0, z1 = z_a[seg_of], z_b[seg_of]
    s3 = s_img * z0 / ((1 - s_img) * z1 + s_img * z0)  # same points on the 3-D segment
    p0, p1 = A[seg_of], B[seg_of]
    d = B - A
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return p0 + s3[:, None] * (p1 - p0), d[seg_of], seg_of


def _segment_samples(
    p0: np.ndarray,
    p1: np.ndarray,
    T_cam_obj: np.ndarray,
    camera: CameraModel,
    spacing_px: float,
    near_m: float,
) -> np.ndarray:
    """Parameters t (K,) in (0, 1) of points on the segment p0-p1 (3,) [m, object frame]
    evenly spaced about spacing_px [px] apart in the image (none where an end is nearer
    than near_m [m] to the camera plane)."""
    P = transform_points(T_cam_obj, np.stack([p0, p1]))
    uv, in_front = camera.project_masked(P, near_m)
    if not in_front.all():
        return np.zeros(0)
    n = int(np.linalg.norm(uv[1] - uv[0]) / spacing_px)
    if n < 1:
        return np.zeros(0)
    s = (np.arange(n) + 0.5) / n  # image parameter
    z0, z1 = P[0, 2], P[1, 2]
    return s * z0 / ((1 - s) * z1 + s * z0)  # 3-D parameter of the same points


_NO_SAMPLES = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool))
_RIM_POINTS = 96  # rim points used to measure a rim's image perimeter


def cylinder_samples(
    cyl: Cylinder,
    c_obj: np.ndarray,
    T_cam_obj: np.ndarray,
    camera: CameraModel,
    spacing_px: float,
    max_face_angle: float,
    near_m: float,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(points (K, 3) [m], tangents (K, 3), bends (K, 3) [1/m], outline flags (K,)) of the
    visible parts of both rims, then both limbs, of a cylinder seen from the camera at
    c_obj (3,) [m, object frame], pose T_cam_obj (4, 4); max_face_angle [rad] as for a
    box's faces, near_m [m] the nearest a point may be to the camera plane."""
    r = cyl.radius
    cos_max = math.cos(max_face_angle)
    out = []
    for z, cap_normal in ((cyl.z0, -1.0), (cyl.z1, 1.0)):
        a = np.linspace(0.0, 2 * np.pi, _RIM_POINTS, endpoint=False)
        ring = np.column_stack([r * np.cos(a), r * np.sin(a), np.full(len(a), z)])
        P = transform_points(T_cam_obj, ring)
        to_centre = c_obj - np.array([0.0, 0.0, z])
        cap_angle = math.acos(cap_normal * to_centre[2] / np.linalg.norm(to_centre))
        grazing = max_face_angle <= cap_angle < math.pi / 2  # as for a box's faces
        uv, in_front = camera.project_masked(P, near_m)
        if grazing or not in_front.all():
            out.append(_NO_SAMPLES)
            continue
        perimeter = np.sum(np.linalg.norm(np.roll(uv, -1, axis=0) - uv, axis=1))
        a = np.linspace(0.0, 2 * np.pi, max(int(perimeter / spacing_px), 1), endpoint=False)
        radial = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
        ring = np.column_stack([r * radial[:, :2], np.full(len(a), z)])
        to_cam = c_obj - ring
        dist = np.linalg.norm(to_cam, axis=1)
        cap_vis = cap_normal * to_cam[:, 2] / dist > cos_max
        side_vis = np.einsum("ij,ij->i", radial, to_cam) / dist > 0.0
        vis = cap_vis | side_vis
        outline = ~((cap_normal * to_cam[:, 2] > 0) & side_vis)
        tangent = np.column_stack([-radial[:, 1], radial[:, 0], np.zeros_like(a)])
        out.append((ring[vis], tangent[vis], -radial[vis] / r, outline[vis]))
    rho = math.hypot(c_obj[0], c_obj[1])
    if rho <= r * 1.001:  # camera inside the cylinder's column: no limbs
        return out + [_NO_SAMPLES] * 2
    phi0, half = math.atan2(c_obj[1], c_obj[0]), math.acos(r / rho)
    for phi in (phi0 - half, phi0 + half):
        p0 = np.array([r * math.cos(phi), r * math.sin(phi), cyl.z0])
        p1 = np.array([p0[0], p0[1], cyl.z1])
        s = _segment_samples(p0, p1, T_cam_obj, camera, spacing_px, near_m)
        out.append(
            (
                p0 + s[:, None] * (p1 - p0),
                np.tile([0.0, 0.0, 1.0], (len(s), 1)),
                np.zeros((len(s), 3)),
                np.ones(len(s), dtype=bool),
            )
        )
    return out
