"""Contrast memory: recall by edge and place, view-relative places of spin-free models."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.pose.contrast import ContrastMemory
from servo.pose.nodes import Nodes


def test_contrast_memory_recalls_by_edge_and_place():
    pts = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, 0.0]])
    nodes = Nodes(pts, np.zeros((3, 2)), np.zeros((3, 2)), np.array([0, 0, 1]), np.ones(3, bool))
    memory = ContrastMemory()
    assert np.isnan(memory.recall(nodes, 3)).all()
    memory.store(nodes, np.array([0, 2]), np.array([[1.0, 2.0, 3.0], [-4.0, -5.0, -6.0]]))
    recalled = memory.recall(nodes, 3)
    assert np.allclose(recalled[0], [1, 2, 3]) and np.allclose(recalled[2], [-4, -5, -6])
    assert np.isnan(recalled[1]).all()  # another place on the same edge: nothing yet
    moved = nodes._replace(points_obj=pts + 0.001)  # within the same 5 mm cell
    assert np.allclose(memory.recall(moved, 3)[0], [1, 2, 3])
    assert np.isnan(memory.recall(nodes, 1)).all()  # grey images: another channel count


def test_view_relative_places_turn_with_the_camera_about_the_axis():
    """For a spin-free model a place is its arc from the camera's azimuth: the model's
    points and the camera turned together about z keep their places; the model turned
    alone (the same points, the camera elsewhere around it) does not."""
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    rim = np.column_stack([0.04 * np.cos(a), 0.04 * np.sin(a), np.full(12, 0.05)])
    nodes = Nodes(rim, np.zeros((12, 2)), np.zeros((12, 2)), np.zeros(12, int), np.ones(12, bool))
    camera = np.array([0.6, 0.1, 0.4])
    memory = ContrastMemory(view_relative=True)
    contrast = np.arange(36, dtype=float).reshape(12, 3)
    memory.store(nodes, np.arange(12), contrast, camera)
    R = so3_exp(np.array([0.0, 0.0, 1.1]))
    turned = nodes._replace(points_obj=rim @ R.T)
    np.testing.assert_allclose(memory.recall(turned, 3, R @ camera), contrast)
    elsewhere = memory.recall(nodes, 3, R @ camera)  # the camera moved, the places not
    assert not np.allclose(np.nan_to_num(elsewhere, nan=-1.0), contrast)
    with pytest.raises(ConfigError, match="camera position"):
        memory.recall(nodes, 3)
