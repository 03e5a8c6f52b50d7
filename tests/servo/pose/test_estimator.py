"""Robust pose fit: Jacobian against finite differences, exact recovery, outlier rejection."""

from __future__ import annotations

import math

import numpy as np

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at, se3_exp, so3_log, transform_points
from servo.objects import object_model
from servo.pose.estimator import (
    _residuals,
    fit_pose,
    normal_distance_jacobian,
    spin_twist,
    tukey_weights,
)
from servo.pose.nodes import project_nodes
from servo.pose.wireframe import box_wireframe, wireframe_for

CAMERA = CameraModel.from_fovy(math.radians(60), 320, 240)


def _pose() -> np.ndarray:
    """T_cam_obj with three faces of the box in view, 0.5 m away, off the image centre."""
    T = invert(look_at(np.array([0.25, -0.35, 0.25]), np.array([0.02, 0.01, -0.01])))
    return T


def _nodes(T):
    return project_nodes(box_wireframe((0.12, 0.055, 0.18)), T, CAMERA, 3.0, math.radians(80))


def test_jacobian_matches_finite_differences():
    T = _pose()
    n = _nodes(T)
    P = transform_points(T, n.points_obj)
    J = normal_distance_jacobian(CAMERA, P, n.normals)
    eps = 1e-6
    for k in range(6):
        d = np.zeros(6)
        d[k] = eps
        _, r1 = _residuals(CAMERA, se3_exp(d) @ T, n.points_obj, n.normals, n.pixels)
        _, r0 = _residuals(CAMERA, se3_exp(-d) @ T, n.points_obj, n.normals, n.pixels)
        np.testing.assert_allclose(J[:, k], (r1 - r0) / (2 * eps), atol=1e-5 * np.abs(J).max())


def test_fit_recovers_the_pose_from_exact_edge_lines(rng):
    T = _pose()
    n = _nodes(T)
    for _ in range(5):
        xi = np.concatenate([rng.uniform(-0.01, 0.01, 3), rng.uniform(-0.05, 0.05, 3)])
        fit = fit_pose(CAMERA, se3_exp(xi) @ T, n.points_obj, n.normals, n.pixels)
        assert np.linalg.norm(fit.T_cam_obj[:3, 3] - T[:3, 3]) < 1e-6
        assert np.linalg.norm(so3_log(fit.T_cam_obj[:3, :3].T @ T[:3, :3])) < 1e-6


def test_tukey_rejects_gross_outliers_that_bias_least_squares(rng):
    T = _pose()
    n = _nodes(T)
    edges = n.pixels + rng.normal(0, 0.2, (len(n.pixels), 1)) * n.normals
    bad = rng.choice(len(edges), len(edges) // 5, replace=False)
    edges[bad] += 6.0 * n.normals[bad]  # a fifth of the nodes on another edge, 6 px off
    start = se3_exp(np.array([0.003, 0.0, 0.0, 0.0, 0.02, 0.0])) @ T
    robust = fit_pose(CAMERA, start, n.points_obj, n.normals, edges, robust=True)
    plain = fit_pose(CAMERA, start, n.points_obj, n.normals, edges, robust=False)
    err = lambda f: np.linalg.norm(f.T_cam_obj[:3, 3] - T[:3, 3])  # noqa: E731
    assert err(robust) < 1.5e-3
    assert err(plain) > 2 * err(robust)
    assert np.all(robust.weights[bad] == 0.0)


def test_a_cans_fit_leaves_its_spin_alone_and_converges(rng):
    # a can 0.52 m away, edges found with 0.3 px of noise, starts 5 mm / 1° off: without
    # the spin held, Gauss-Newton wanders along the all-but-free spin (most fits ran out
    # of iterations, one 7 mm off); with it every fit converges to a few millimetres
    T = invert(look_at(np.array([0.3, -0.35, 0.25]), np.array([0.01, 0.01, 0.03])))
    n = project_nodes(wireframe_for(object_model("soda_can")), T, CAMERA, 3.0, math.radians(87))
    for _ in range(20):
        edges = n.pixels + rng.normal(0, 0.3, (len(n.pixels), 1)) * n.normals
        xi = np.concatenate([rng.normal(0, 0.005, 3), rng.normal(0, 0.02, 3)])
        fit = fit_pose(CAMERA, se3_exp(xi) @ T, n.points_obj, n.normals, edges, free_axis=True)
        assert fit.iterations < 10
        assert np.linalg.norm(fit.T_cam_obj[:3, 3] - T[:3, 3]) < 0.004
        assert math.degrees(math.acos(min(1.0, fit.T_cam_obj[:3, 2] @ T[:3, 2]))) < 1.0
        # the covariance says nothing of the spin: rank 5, the spin's twist its null space
        assert np.abs(fit.covariance @ spin_twist(fit.T_cam_obj)).max() < 1e-15
        assert np.linalg.matrix_rank(fit.covariance, 1e-12) == 5


def test_tukey_weights_shape():
    w = tukey_weights(np.array([0.0, 1.0, 4.0, 5.0]), 1.0)
    assert w[0] == 1.0 and 0 < w[2] < w[1] < 1.0 and w[3] == 0.0
