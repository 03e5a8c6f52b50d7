"""Wire-frames: box topology, back faces hidden, rim and limb geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at, transform_points
from servo.objects import object_model
from servo.pose.wireframe import box_wireframe, wireframe_for

CAMERA = CameraModel.from_fovy(math.radians(60), 320, 240)


def test_box_has_12_edges_each_between_two_outward_faces():
    wf = box_wireframe((0.12, 0.05, 0.2))
    assert len(wf.edges) == 12
    assert all(len(f) == 2 for f in wf.edge_faces)
    # outward: each normal points from the centre to its face
    assert np.all(np.einsum("ij,ij->i", wf.face_normals, wf.face_points) > 0)


def test_back_faces_and_their_edges_are_hidden():
    wf = box_wireframe((0.1, 0.1, 0.1))
    # camera on the +x axis: only the x+ face is visible, so only its 4 edges
    c_obj = np.array([1.0, 0.0, 0.0])
    angles = wf.face_angles(c_obj)
    assert np.sum(angles < math.radians(80)) == 1
    edges = wf.edges[wf.visible_edges(c_obj, math.radians(80))]
    assert len(edges) == 4
    assert np.all(wf.vertices[edges.ravel(), 0] > 0)


def test_samples_lie_on_visible_edges_and_project_evenly():
    wf = box_wireframe((0.12, 0.05, 0.2))
    T_cam_obj = invert(look_at(np.array([0.3, -0.4, 0.3]), np.zeros(3)))
    s = wf.visible_samples(T_cam_obj, CAMERA, 3.0)
    # every sample on one of the 12 edges: two of its coordinates at +-half size
    half = np.array([0.06, 0.025, 0.1])
    on_bound = np.isclose(np.abs(s.points_obj), half, atol=1e-9)
    assert np.all(on_bound.sum(axis=1) >= 2)
    uv = CAMERA.project(transform_points(T_cam_obj, s.points_obj))
    for e in np.unique(s.edge_id):
        gaps = np.linalg.norm(np.diff(uv[s.edge_id == e], axis=0), axis=1)
        assert np.allclose(gaps, gaps[0], rtol=1e-6)  # regular in the image (perspective-exact)
        assert 1.5 <= gaps[0] <= 6.0


def test_edges_crossing_the_near_plane_are_cut_there_not_dropped():
    """A box held right in front of the camera, its near corners 2 cm behind the near
    plane: the edges running away from the camera keep their samples beyond the plane
    (on the edge, evenly spaced), none nearer than it."""
    wf = box_wireframe((0.12, 0.05, 0.2))
    # the box's long axis along the optical axis, its near face 3 cm from the camera
    T_cam_obj = np.eye(4)
    T_cam_obj[:3, 3] = [0.0, 0.1, 0.13]  # z from 0.03 to 0.23 m, its y- face seen
    near = 0.05
    s = wf.visible_samples(T_cam_obj, CAMERA, 3.0, near_m=near)
    P = transform_points(T_cam_obj, s.points_obj)
    assert len(P) and P[:, 2].min() >= near - 1e-9
    # the four edges along the object's z axis cross the plane: they keep their far part
    crossing = np.flatnonzero(np.abs(np.diff(wf.vertices[wf.edges][:, :, 2], axis=1))[:, 0] > 0)
    kept = np.intersect1d(crossing, s.edge_id)
    assert len(kept) >= 1
    for e in kept:
        z = P[s.edge_id == e, 2]
        assert z.min() < near + 0.02 and z.max() > 0.2  # from near the plane to the far end
        uv = CAMERA.project(P[s.edge_id == e])
        gaps = np.linalg.norm(np.diff(uv, axis=0), axis=1)
        assert np.allclose(gaps, gaps[0], rtol=1e-6)


def test_cylinder_limbs_are_tangent_to_the_viewing_rays():
    model = object_model("soda_can")
    wf = wireframe_for(model)
    T_obj_cam = look_at(np.array([0.25, 0.3, 0.2]), np.zeros(3))
    s = wf.visible_samples(invert(T_obj_cam), CAMERA, 3.0)
    limbs = s.edge_id >= 2  # rims are 0, 1; limbs 2, 3 of the first cylinder
    assert limbs.sum() > 10
    p = s.points_obj[limbs]
    radial = np.column_stack([p[:, 0], p[:, 1], np.zeros(len(p))])
    ray = p - T_obj_cam[:3, 3]
    cos = np.einsum("ij,ij->i", radial, ray) / (
        np.linalg.norm(radial, axis=1) * np.linalg.norm(ray, axis=1)
    )
    assert np.all(np.abs(cos) < 1e-9)  # the surface normal is perpendicular to the ray
    # seen from above, the whole top rim is visible and half of the bottom one
    top, bottom = s.edge_id == 1, s.edge_id == 0
    assert top.sum() > 1.6 * bottom.sum()


def test_edges_of_a_grazing_face_are_dropped_and_outline_edges_flagged():
    wf = box_wireframe((0.1, 0.1, 0.1))
    # the x+ face seen nearly straight on, the y- face at 85°: still towards the camera
    c_obj = np.array([1.0, -0.14, 0.0])
    angles = np.degrees(wf.face_angles(c_obj))
    grazing = int(np.argmin(np.abs(angles - 85.0)))
    assert 80.0 < angles[grazing] < 90.0
    tracked = wf.edges[wf.visible_edges(c_obj, math.radians(80))]
    grazing_face = set(wf.faces[grazing])
    assert all(not set(e) <= grazing_face for e in tracked.tolist())
    assert len(tracked) == 3  # the x+ face's edges but the crease with the grazing face
    T_cam_obj = invert(look_at(c_obj * 0.5, np.zeros(3)))
    s = wf.visible_samples(T_cam_obj, CAMERA, 3.0)
    assert np.all(s.outline)  # the other neighbours of x+ face away: all outline


def test_only_a_model_of_cylinders_is_spin_free():
    assert wireframe_for(object_model("soup_can")).spin_free
    assert wireframe_for(object_model("cup")).spin_free
    assert not box_wireframe((0.1, 0.05, 0.2)).spin_free


def test_face_widths_are_area_over_longest_side():
    """A box's faces in pixels: a 40 x 10 px rectangle is 10 px wide, a
    square of side 8 px is 8 px wide (vertex pixels given directly)."""
    wf = box_wireframe((0.1, 0.2, 0.3))
    uv = np.zeros((8, 2))
    f_rect, f_square = wf.faces[0], wf.faces[1]
    uv[f_rect] = [[0, 0], [40, 0], [40, 10], [0, 10]]
    uv[f_square] = [[100, 100], [108, 100], [108, 108], [100, 108]]
    widths = wf.face_widths_px(uv)
    assert widths[0] == pytest.approx(10.0)
    assert widths[1] == pytest.approx(8.0)


def test_a_face_kept_from_the_last_pose_stays_visible_down_to_its_keep_width():
    """A side face 3-4 px wide is grazing at the 4 px threshold (its edges and its
    neighbours' there are dropped) but tracked with a per-face threshold of 3 px for
    it (the tracker's hysteresis for a face seen at the last accepted pose)."""
    wf = box_wireframe((0.1, 0.1, 0.1))
    side = int(np.argmin(wf.face_normals[:, 1]))  # the y- face
    narrow = None
    for y in np.linspace(-0.09, -0.3, 106):  # turn the camera until y- is 3-4 px wide
        c_obj = np.array([0.6, y, 0.0])
        T_cam_obj = invert(look_at(c_obj, np.zeros(3)))
        uv = CAMERA.project(transform_points(T_cam_obj, wf.vertices))
        widths = wf.face_widths_px(uv)
        if wf.face_angles(c_obj)[side] < math.pi / 2 and 3.2 < widths[side] < 3.8:
            narrow = (c_obj, T_cam_obj, widths)
            break
    assert narrow is not None
    c_obj, T_cam_obj, widths = narrow
    angle = math.radians(87)
    plain = wf.visible_edges(c_obj, angle, widths, 4.0)
    thresholds = np.full(len(wf.faces), 4.0)
    thresholds[side] = 3.0
    kept = wf.visible_edges(c_obj, angle, widths, thresholds)
    side_edges = np.array([set(e) <= set(wf.faces[side]) for e in wf.edges.tolist()])
    assert not np.any(plain & side_edges) and np.all(kept[side_edges])
    assert kept.sum() > plain.sum()
    s_plain = wf.visible_samples(T_cam_obj, CAMERA, 3.0, angle)
    s_kept = wf.visible_samples(T_cam_obj, CAMERA, 3.0, angle, min_face_width_px=thresholds)
    assert len(s_kept.points_obj) > len(s_plain.points_obj)
    assert not s_plain.faces_visible[side] and s_kept.faces_visible[side]
    assert np.array_equal(s_kept.faces_visible, wf.visible_faces(c_obj, angle, widths, thresholds))
