"""Tracking nodes: the curvature of a projected rim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at, transform_points
from servo.objects import object_model
from servo.pose.nodes import project_nodes
from servo.pose.wireframe import wireframe_for

CAMERA = CameraModel.from_fovy(math.radians(60), 320, 240)


def test_node_curvature_is_that_of_the_projected_rim():
    """project_nodes' curvature against the projected rim's own: the second derivative of
    densely projected rim points with respect to image arc length, along the normal."""
    model = object_model("soda_can")
    wf = wireframe_for(model)
    T_cam_obj = invert(look_at(np.array([0.3, -0.25, 0.22]), np.array([0.01, 0.0, 0.02])))
    nodes = project_nodes(wf, T_cam_obj, CAMERA, 3.0, math.radians(87))
    r, h = model.size
    rims = nodes.edge_id < 2
    assert rims.sum() > 20 and np.all(np.abs(nodes.curvature[nodes.edge_id >= 2]) < 1e-12)
    for i in np.flatnonzero(rims):
        p = nodes.points_obj[i]
        a0, eps = math.atan2(p[1], p[0]), 1e-3
        ring = np.array(
            [[r * math.cos(a), r * math.sin(a), p[2]] for a in (a0 - eps, a0, a0 + eps)]
        )
        uv = CAMERA.project(transform_points(T_cam_obj, ring))
        d1 = (uv[2] - uv[0]) / (2 * eps)
        d2 = (uv[2] - 2 * uv[1] + uv[0]) / eps**2
        expected = float(nodes.normals[i] @ d2) / float(d1 @ d1)
        assert nodes.curvature[i] == pytest.approx(expected, rel=1e-3, abs=1e-4)
    # the far half of the top rim bends inwards, away from its outward normal
    top = np.flatnonzero((nodes.edge_id == 1) & nodes.outline)
    centre = CAMERA.project(T_cam_obj[:3, 3][None])[0]
    outward = np.sign(np.einsum("ij,ij->i", nodes.normals[top], nodes.pixels[top] - centre))
    assert np.all(outward * nodes.curvature[top] < 0)
