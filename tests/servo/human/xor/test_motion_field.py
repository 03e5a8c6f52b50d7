"""Ray-cast model rendering, multi-view texturing and the corrective motion field
[001 §7–9] on a small synthetic articulated body (no simulator)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.body import rasterise_views
from servo.human.common.model_render import cast_views, psnr, ray_capsule_distance, render_textured
from servo.human.xor.motion_field import CorrectiveMotionField, MotionFieldConfig, capsule_vertices

CAM = CameraModel.from_fovy(math.radians(45), 320, 240)
LEVELS = ((("root",),), (("shoulder_y", "shoulder_z"),), (("elbow",),))


def _joints(model, q):
    pos, rot = model.forward(q)
    return np.vstack([pos, pos[2] + rot[2] @ [0.3, 0, 0]])


Q_T = np.array([0.0, 0.0, 1.0, 1, 0, 0, 0, -0.5, 0.3, 0.8])


def test_ray_capsule_distance_is_exact_on_the_side_the_cap_and_a_miss():
    ends = np.array([[[0.0, -0.2, 2.0], [0.0, 0.2, 2.0]]] * 3)  # along y, 2 m ahead
    radius = np.full(3, 0.1)
    dirs = np.array([[0, 0, 1.0], [0, 0.3, 2.0], [0.2, 0, 1.0]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    d = ray_capsule_distance(np.zeros(3), dirs, ends, radius)
    assert d[0] == pytest.approx(1.9, abs=1e-12)  # the cylinder's near side
    # the second ray meets the cap sphere at y = 0.2: solve |s dir - c|^2 = r^2
    c = np.array([0.0, 0.2, 2.0])
    b = dirs[1] @ c
    assert d[1] == pytest.approx(b - math.sqrt(b * b - (c @ c - 0.01)), abs=1e-12)
    assert np.isinf(d[2])


def test_the_ray_cast_model_matches_its_silhouette_and_true_depth(camera_ring, textured_arm):
    arm, render, _ = textured_arm
    model, poses = arm(), camera_ring(4, 3.0, 1.0, (0, 0, 1.0), 0.3)
    geometry = cast_views(model, Q_T, [CAM] * 4, poses)
    ends, radius = model.capsules_world(Q_T)
    for geo, mask, T in zip(
        geometry, rasterise_views(ends, radius, [CAM] * 4, poses), poses, strict=True
    ):
        assert (geo.mask & mask).sum() / (geo.mask | mask).sum() > 0.95
        # every surface point lies on its capsule's surface, at the depth its pixel reports
        pa, pb = ends[geo.body, 0], ends[geo.body, 1]  # capsule index == body index here
        u = np.clip(
            np.einsum("pi,pi->p", geo.points - pa, pb - pa) / np.sum((pb - pa) ** 2, 1), 0, 1
        )
        dist = np.linalg.norm(geo.points - (pa + u[:, None] * (pb - pa)), axis=1)
        assert np.allclose(dist, radius[geo.body], atol=1e-9)
        z = (geo.points - T[:3, 3]) @ T[:3, 2]
        assert np.allclose(z, geo.depth[geo.pixels[:, 0], geo.pixels[:, 1]], atol=1e-9)


def test_the_textured_model_reproduces_the_views_at_the_true_pose_only(camera_ring, textured_arm):
    arm, render, _ = textured_arm
    model, poses = arm(), camera_ring(6, 3.0, 1.0, (0, 0, 1.0), 0.3)
    images, sils = render(model, Q_T, poses, CAM)
    # left out, each view is textured from the other five: a view-independent texture
    # comes back; three centimetres off, the texture and the outline no longer fit
    for q, lo, hi in ((Q_T, 27.0, np.inf), (Q_T + np.r_[0.03, 0, 0, 0, 0, 0, 0, 0, 0, 0], 0, 15)):
        rendered, geometry = render_textured(
            model, q, [CAM] * 6, poses, q, images, leave_view_out=True
        )
        values = [
            psnr(r, np.asarray(i) * s[..., None], s | g.mask)
            for r, i, s, g in zip(rendered, images, sils, geometry, strict=True)
        ]
        assert lo < np.mean(values) < hi


def test_exact_goals_move_the_model_onto_the_pose_they_came_from(camera_ring, textured_arm):
    arm, render, _ = textured_arm
    model, poses = arm(), camera_ring(6, 3.0, 1.0, (0, 0, 1.0), 0.3)
    mf = CorrectiveMotionField(model, [CAM] * 6, poses, levels=LEVELS)
    q_sil = Q_T + np.array([0.015, -0.01, 0.01, 0, 0, 0, 0, 0.06, -0.05, 0.07])
    q_sil[3:7] = [math.cos(0.03), 0, math.sin(0.03), 0]  # and a 3.4 degree turn of the root
    goals, _ = mf.vertices.world(model, Q_T)
    q, stats = mf.update_pose(q_sil, goals)
    assert stats["groups_corrected"] == 3
    # Horn's closed form level by level: the root, the 2-DOF shoulder, the elbow hinge
    assert np.allclose(_joints(model, q), _joints(model, Q_T), atol=1e-6)
    assert np.allclose(q[7:], Q_T[7:], atol=1e-6)


def test_the_motion_field_corrects_a_silhouette_pose_from_texture(camera_ring, textured_arm):
    arm, render, _ = textured_arm
    model, poses = arm(), camera_ring(6, 3.0, 1.0, (0, 0, 1.0), 0.3)
    mf = CorrectiveMotionField(model, [CAM] * 6, poses, levels=LEVELS)
    q_prev = Q_T - np.array([0.02, 0, 0, 0, 0, 0, 0, 0.05, 0.0, -0.06])
    images_prev, _ = render(model, q_prev, poses, CAM)
    images, sils = render(model, Q_T, poses, CAM)
    # a silhouette fit off by 1-1.5 cm and 3-4 degrees per joint
    q_sil = Q_T + np.array([0.012, -0.008, 0.006, 0, 0, 0, 0, 0.06, -0.05, 0.07])
    q, stats = mf.correct(q_sil, q_prev, images_prev, images, sils)
    start = np.linalg.norm(_joints(model, q_sil) - _joints(model, Q_T), axis=1).mean()
    err = np.linalg.norm(_joints(model, q) - _joints(model, Q_T), axis=1).mean()
    assert stats["with_flow"] > 200 and stats["groups_corrected"] == 3
    assert err < 0.35 * start
    # where the silhouette pose is already right the field leaves it there
    q_same, _ = mf.correct(Q_T, q_prev, images_prev, images, sils)
    assert np.linalg.norm(_joints(model, q_same) - _joints(model, Q_T), axis=1).max() < 0.004


def test_vertices_lie_on_the_capsules_and_bad_input_is_named(textured_arm):
    model = textured_arm[0]()
    v = capsule_vertices(model, 0.02)
    ends, r = model.capsule_ends[v.body], model.capsule_radius[v.body]
    pa, pb = ends[:, 0], ends[:, 1]
    u = np.clip(np.einsum("pi,pi->p", v.local - pa, pb - pa) / np.sum((pb - pa) ** 2, 1), 0, 1)
    assert np.allclose(np.linalg.norm(v.local - (pa + u[:, None] * (pb - pa)), axis=1), r)
    assert np.allclose(np.linalg.norm(v.normals, axis=1), 1.0)
    with pytest.raises(ConfigError, match="min_views"):
        MotionFieldConfig(min_views=1)
    mf = CorrectiveMotionField(model, [CAM] * 2, [np.eye(4)] * 2, levels=LEVELS)
    with pytest.raises(ConfigError, match="2 images expected"):
        mf.correct(Q_T, Q_T, [np.zeros((240, 320, 3))] * 2, [np.zeros((240, 320, 3))], [None] * 2)
