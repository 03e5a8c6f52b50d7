"""The segmented template of [003 §IV-A]: mesh, geodesic segmentation, labelled voxels."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.human.apf.segmented_template import (
    hull_mesh,
    label_voxels,
    sample_segments,
    segment_mesh,
)
from servo.human.apf.twist_skeleton import skeleton_from_body
from servo.human.common.body import closest_on_capsules
from servo.human.common.hull import VisualHull, VoxelGrid

GRID = VoxelGrid.cube((-0.9, -0.5, 0.0), (0.9, 0.5, 1.8), 90)  # 2 cm voxels


@pytest.fixture(scope="module")
def standing(humanoid, capsule_hull):
    model, q = humanoid
    skeleton, capsule_segment = skeleton_from_body(model, q)
    return model, q, skeleton, capsule_segment, capsule_hull(model, q, GRID)


def _nearest_capsule_segment(model, q, capsule_segment, points):
    ends, radius = model.capsules_world(q)
    return capsule_segment[closest_on_capsules(points, ends, radius)[0]]


def test_the_mesh_lies_on_the_hull_surface():
    centre, radius = np.array([0.1, -0.05, 0.9]), 0.3
    P = GRID.centres()
    hull = VisualHull(GRID, np.flatnonzero(np.linalg.norm(P - centre, axis=1) <= radius))
    vertices, faces = hull_mesh(hull)
    r = np.linalg.norm(vertices - centre, axis=1)
    voxel = GRID.voxel_size_m[0]
    assert np.all(np.abs(r - radius) < voxel)  # the iso-surface between in- and outside
    assert faces.shape[1] == 3 and faces.max() < len(vertices)
    with pytest.raises(ConfigError, match="empty"):
        hull_mesh(VisualHull(GRID, np.zeros(0, dtype=np.int64)))


def test_geodesic_segmentation_agrees_with_the_body_parts(standing):
    model, q, skeleton, capsule_segment, hull = standing
    vertices, faces = hull_mesh(hull)
    labels = segment_mesh(vertices, faces, skeleton)
    truth = _nearest_capsule_segment(model, q, capsule_segment, vertices)
    assert np.all(np.bincount(labels, minlength=15) > 0)
    assert np.mean(labels == truth) > 0.9
    for s in range(15):  # every segment mostly right
        assert np.mean(truth[labels == s] == s) > 0.6, skeleton.segment_names[s]


def test_voxels_take_their_nearest_vertex_label():
    vertices = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 2.0, 0]])
    labels = label_voxels(np.array([[0.2, 0, 0], [0.8, 0.1, 0], [0.1, 1.5, 0]]), vertices,
                          np.array([4, 7, 9]))  # fmt: skip
    assert labels.tolist() == [4, 7, 9]


def test_samples_are_equal_per_segment_and_drawn_from_it():
    labels = np.repeat([0, 1, 2], [500, 40, 0])
    picks = sample_segments(labels, 3, 0.3, np.random.default_rng(0))
    n = round(0.3 * 540 / 3)
    assert [len(p) for p in picks] == [n, n, 0]
    assert np.all(labels[picks[0]] == 0) and np.all(labels[picks[1]] == 1)
    assert len(np.unique(picks[0])) == n  # without replacement where there are enough
