"""Bounding edges and coloured surface points on a textured sphere seen by a camera ring."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import transform
from servo.human.common import VoxelGrid, carve
from servo.human.sfs.csp import CspConfig, colored_surface_points

CAM = CameraModel.from_fovy(math.radians(40), 240, 180)
CENTRE, RADIUS = np.array([0.05, -0.04, 1.0]), 0.3


def test_csps_lie_on_the_surface_where_the_colours_agree(camera_ring, textured_sphere):
    render, _colour = textured_sphere
    poses = camera_ring(8, 2.0, 1.6, CENTRE, 0.1)
    views = [render(CAM, T, transform(np.eye(3), CENTRE), RADIUS) for T in poses]
    images, sils = [v[0] for v in views], [v[1] for v in views]
    config = CspConfig(boundary_step_px=4, near_m=1.2, far_m=2.8, step_m=0.004)
    grid = VoxelGrid.cube(CENTRE - 0.45, CENTRE + 0.45, 64)
    hull = carve(grid, sils, [CAM] * 8, poses).points()
    csp = colored_surface_points(images, sils, [CAM] * 8, poses, hull, config)
    assert len(csp.points) > 200 and set(csp.source_view) == set(range(8))
    off = np.abs(np.linalg.norm(csp.points - CENTRE, axis=1) - RADIUS)
    assert np.median(off) < 0.004 and np.percentile(off, 90) < 0.01
    # their colour is the texture's there
    n = (csp.points - CENTRE) / np.linalg.norm(csp.points - CENTRE, axis=1, keepdims=True)
    assert np.median(np.abs(csp.colours - _colour(n)).max(axis=1)) < 12
    # without the visibility test, views behind the sphere spoil the colour match
    blind = colored_surface_points(images, sils, [CAM] * 8, poses, None, config)
    off_blind = np.abs(np.linalg.norm(blind.points - CENTRE, axis=1) - RADIUS)
    assert np.median(off_blind) > np.median(off)


def test_bad_input_is_named():
    img, sil = np.zeros((180, 240, 3), np.uint8), np.zeros((180, 240), bool)
    with pytest.raises(ConfigError, match="as many images"):
        colored_surface_points([img], [sil, sil], [CAM, CAM], [np.eye(4)] * 2)
    with pytest.raises(ConfigError, match="min_views"):
        CspConfig(min_views=1)
