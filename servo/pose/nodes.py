"""Tracking nodes: the model's sample points along its visible edges, projected [004 §5.3].

For a pose, the visible model edges are projected into the image and nodes are placed
at regular image intervals along them. Each node carries its model point, its pixel,
the unit image normal of its edge (the direction of the 1-D edge search), and the
curvature of the projected edge at it (a rim's image bends; straight edges do not).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from servo.geometry.boxes import segments_blocked
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import transform_points
from servo.pose.wireframe import Wireframe


class Nodes(NamedTuple):
    """Tracking nodes: model points (N, 3), pixels (N, 2), unit normals (N, 2), edge, outline,
    and curvature (N,) [1/px]: how the projected edge bends towards its normal (None: straight);
    faces_visible (F,) bool: the model's faces visible from the pose they were projected at
    (None: a model without faces).
    """

    points_obj: np.ndarray
    pixels: np.ndarray
    normals: np.ndarray
    edge_id: np.ndarray
    outline: np.ndarray
    curvature: np.ndarray | None = None
    faces_visible: np.ndarray | None = None


def _image_derivative(
    camera: CameraModel, P: np.ndarray, inv_z: np.ndarray, D: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(du, dv) (N,) [px per unit of D]: the derivative of the pixels of camera-frame points
    P (N, 3) [m] (inv_z (N,) = 1 / their depth) along directions D (N, 3)."""
    du = camera.fx * (D[:, 0] - P[:, 0] * inv_z * D[:, 2]) * inv_z
    dv = camera.fy * (D[:, 1] - P[:, 1] * inv_z * D[:, 2]) * inv_z
    return du, dv


def project_nodes(
    wireframe: Wireframe,
    T_cam_obj: np.ndarray,
    camera: CameraModel,
    spacing_px: float,
    max_face_angle: float,
    margin_px: float = 2.0,
    occluders: tuple = (),
    min_face_width_px: float | np.ndarray = 4.0,
) -> Nodes:
    """Tracking nodes of the visible model edges that fall inside the image.

    Args:
        wireframe: the object model.
        T_cam_obj: (4, 4) the model's pose in the camera frame.
        camera: intrinsics.
        spacing_px: image distance between neighbouring nodes along an edge [px].
        max_face_angle: faces seen more obliquely are hidden [rad].
        margin_px: nodes nearer the image border are left out [px].
        occluders: known boxes in the camera frame (CameraFrame.occluders); the
            nodes they hide from the camera are left out.
        min_face_width_px: a number, or one per face (F,) (Wireframe.visible_samples) [px].

    A node's curvature is that of the projected edge at it, signed along its
    normal: the second derivative of the image point with respect to image
    arc length, dotted with the normal (an ellipse seen from outside: negative
    along its outward normal, 1 / its radius of curvature in px).
    """
    s = wireframe.visible_samples(
        T_cam_obj, camera, spacing_px, max_face_angle, min_face_width_px=min_face_width_px
    )
    if len(s.points_obj) == 0:
        z2, z3 = np.zeros((0, 2)), np.zeros((0, 3))
        no_int, no_bool = np.zeros(0, dtype=int), np.zeros(0, dtype=bool)
        return Nodes(z3, z2, z2, no_int, no_bool, np.zeros(0), s.faces_visible)
    R = T_cam_obj[:3, :3]
    P = transform_points(T_cam_obj, s.points_obj)  # in front: visible_samples keeps z >= near_m
    uv = camera.project(P)
    # image direction of the edge: derivative of the projection along the tangent
    D = s.tangents_obj @ R.T
    inv_z = 1.0 / P[:, 2]
    du, dv = _image_derivative(camera, P, inv_z, D)
    norm = np.hypot(du, dv)
    keep = camera.in_image(uv, margin_px) & (norm > 1e-9)
    if occluders:
        keep &= ~segments_blocked(P, occluders)
    normals = np.column_stack([-dv, du])[keep] / norm[keep, None]
    # second derivative along the 3-D arc: the bend's projection and the perspective term
    bu, bv = _image_derivative(camera, P, inv_z, s.bends_obj @ R.T)
    duu = bu - 2 * D[:, 2] * inv_z * du
    dvv = bv - 2 * D[:, 2] * inv_z * dv
    n2 = norm[keep] ** 2
    curvature = (normals[:, 0] * duu[keep] + normals[:, 1] * dvv[keep]) / n2
    return Nodes(
        s.points_obj[keep],
        uv[keep],
        normals,
        s.edge_id[keep],
        s.outline[keep],
        curvature,
        s.faces_visible,
    )
