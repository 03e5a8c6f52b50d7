"""Model edges behind a known occluder (the robot's gripper) are not tracked."""

from __future__ import annotations

import math

import numpy as np

from servo.geometry.boxes import OrientedBox, segments_blocked
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, transform
from servo.objects import object_model
from servo.pose.nodes import project_nodes
from servo.pose.wireframe import wireframe_for

CAM = CameraModel.from_fovy(math.radians(45), 320, 240)
T_CAM_OBJ = transform(so3_exp(np.array([1.9, 0.0, 0.5])), [0.0, 0.0, 0.6])


def _nodes(occluders=()):
    wf = wireframe_for(object_model("rice_package"))
    return project_nodes(wf, T_CAM_OBJ, CAM, 3.0, math.radians(87), occluders=occluders)


def _points_cam(nodes):
    return nodes.points_obj @ T_CAM_OBJ[:3, :3].T + T_CAM_OBJ[:3, 3]


def test_nodes_behind_a_box_are_dropped_and_only_those():
    free = _nodes()
    # a box 10 cm in front of the object covering its left part
    box = OrientedBox(transform(np.eye(3), [-0.04, 0.0, 0.5]), np.array([0.04, 0.2, 0.01]))
    hidden = segments_blocked(_points_cam(free), [box])
    assert 0.2 < hidden.mean() < 0.8  # the box covers part of the object
    masked = _nodes((box,))
    assert len(masked.pixels) == (~hidden).sum()
    assert not segments_blocked(_points_cam(masked), [box]).any()
    # the same box behind the object hides nothing
    behind = OrientedBox(transform(np.eye(3), [-0.04, 0.0, 0.8]), np.array([0.04, 0.2, 0.01]))
    assert len(_nodes((behind,)).pixels) == len(free.pixels)
