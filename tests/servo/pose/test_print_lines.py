"""Printed lines as model edges: found in a face's texture, placed on the box, seen in renders."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.tasks.model_tracking import render_model_sequence
from servo.errors import ConfigError, ModelError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at, so3_log
from servo.interfaces import CameraFrame, TrackStatus
from servo.objects import object_model
from servo.pose import EdgeModelTracker, EdgeTrackerConfig
from servo.pose.moving_edges import search_along_normals, search_image
from servo.pose.nodes import project_nodes
from servo.pose.print_lines import box_print_lines, find_print_lines
from servo.pose.wireframe import Wireframe, wireframe_for

CAMERA = CameraModel.from_fovy(math.radians(60), 320, 240)
PX_PER_M = 2000.0  # models_mjcf/props/generate_props.py's texture resolution


def _face_texture(h: int = 120, w: int = 200) -> np.ndarray:
    img = np.zeros((h, w, 3), np.uint8)
    img[:] = (90, 40, 150)
    return img


def test_a_band_border_is_found_and_bars_text_and_borders_are_not():
    img = _face_texture()
    img[:30] = (20, 20, 40)  # a dark band across the face: its border at row 30
    img[70:100:, 20:80:3] = 255  # bars 1 px wide every 3 px (a barcode)
    for x in range(100, 190, 16):  # dashes 10 px long, 6 px apart (a line of text)
        img[85:95, x : x + 10] = 255
    img[:, 196:] = (20, 20, 40)  # a band 4 px (2 mm) from the face's border
    lines = find_print_lines(img, PX_PER_M)
    assert len(lines) == 1
    (p, q) = lines[0]
    assert p[1] == q[1] == 30  # the boundary between texture rows 29 and 30
    assert p[0] <= 2 and q[0] >= 194  # along the face up to the dark edge band


def test_the_raisin_box_side_band_border_lies_where_the_generator_printed_it():
    # generate_props.design_panel("side"): the top 18 % of the panel's 260 rows are a band
    size = np.array(object_model("raisin_box").size)
    half = size / 2
    segments, normals = box_print_lines("raisin_box")
    assert len(segments) >= 4
    # every line on its face's plane, inside the face
    axis = np.argmax(np.abs(normals), axis=1)
    for seg, n, a in zip(segments, normals, axis, strict=True):
        assert np.allclose(seg[:, a], np.sign(n[a]) * half[a], atol=1e-6)
        assert np.all(np.abs(seg) <= half + 1e-6)
    z_band = half[2] - int(0.18 * 260) / PX_PER_M
    on_sides = [
        seg
        for seg, a in zip(segments, axis, strict=True)
        if a == 0 and np.allclose(seg[:, 2], z_band, atol=2e-4)
    ]
    assert len(on_sides) == 2  # the two narrow sides (x-, x+)
    for seg in on_sides:  # across the whole 4 cm side
        assert abs(seg[1, 1] - seg[0, 1]) == pytest.approx(size[1], abs=1e-3)


def test_printed_lines_are_sampled_on_visible_faces_only_and_never_as_outline():
    wf = wireframe_for(object_model("raisin_box"), print_lines=True)
    assert len(wf.print_lines) and len(wireframe_for(object_model("raisin_box")).print_lines) == 0
    # from above and in front of the x+ side: the top and x+ faces are visible
    T_cam_obj = invert(look_at(np.array([0.35, 0.05, 0.3]), np.zeros(3)))
    s = wf.visible_samples(T_cam_obj, CAMERA, 3.0)
    printed = s.edge_id >= wf.first_print_id
    assert printed.any() and not s.outline[printed].any()
    faces = wf.print_faces[s.edge_id[printed] - wf.first_print_id]
    assert np.all(s.faces_visible[faces])
    assert not np.all(s.faces_visible)


@pytest.mark.render
def test_printed_lines_at_the_true_pose_fall_on_the_rendered_print():
    seq = render_model_sequence(
        "raisin_box", 2, 10, 0.5, 0.45, sweep_deg=10, occlusion=False, lighting_change=False
    )
    wf = wireframe_for(object_model("raisin_box"), print_lines=True)
    distances = []
    for img, T in zip(seq.frames, seq.T_cam_obj, strict=True):
        nodes = project_nodes(wf, T, seq.camera, 3.0, math.radians(87.0))
        printed = nodes.edge_id >= wf.first_print_id
        m = search_along_normals(
            search_image(img), nodes.pixels[printed], nodes.normals[printed], 4, 6.0
        )
        assert m.found.mean() > 0.7
        distances.extend(np.abs(m.distance[m.found]).tolist())
    assert len(distances) > 50
    assert np.median(distances) < 0.5  # px: the texture's lines are where the model has them


@pytest.mark.render
def test_printed_lines_hold_the_raisin_box_seen_along_its_large_faces():
    # seed 4: frames 44-65 look along the box's two 9 x 13 cm faces, where the top/side
    # crease is the one edge that sees the turn about its 4 cm axis and a printed band
    # as dark as the top hides it
    seq = render_model_sequence("raisin_box", 4, 100, occlusion=False)

    def worst_rotation_deg(config: EdgeTrackerConfig) -> float:
        tracker = EdgeModelTracker(config)
        first = 30
        frame = CameraFrame("standalone", seq.frames[first], seq.camera, np.eye(4), 0.0)
        tracker.start(frame, "raisin_box", seq.T_cam_obj[first])
        worst = 0.0
        for k in range(first + 1, 66):  # errors over the whole stretch
            frame = CameraFrame("standalone", seq.frames[k], seq.camera, np.eye(4), 0.04 * k)
            track = tracker.update(frame)
            assert track.status is TrackStatus.OK
            R_err = seq.T_cam_obj[k][:3, :3].T @ track.T_cam_obj[:3, :3]
            worst = max(worst, math.degrees(float(np.linalg.norm(so3_log(R_err)))))
        return worst

    assert worst_rotation_deg(EdgeTrackerConfig(print_lines=False)) > 4.0
    assert worst_rotation_deg(EdgeTrackerConfig()) < 3.0


def test_bad_print_line_input_is_named():
    box = wireframe_for(object_model("raisin_box"))
    line = np.array([[[0.0, -0.02, 0.0], [0.01, -0.02, 0.0]]])
    with pytest.raises(ModelError, match="face index"):
        Wireframe(box.vertices, box.faces, print_lines=line, print_faces=np.array([6]))
    with pytest.raises(ModelError, match="no_such_box"):
        box_print_lines("no_such_box")


def test_the_box_s_half_turns_are_its_symmetries_and_none_for_a_can():
    wf = wireframe_for(object_model("raisin_box"), print_lines=True)
    turns = wf.symmetries
    assert len(turns) == 4 and np.allclose(turns[0], np.eye(3))
    for R in turns:  # each maps the corners onto corners
        moved = wf.vertices @ R.T
        assert np.allclose(np.sort(moved, axis=0), np.sort(wf.vertices, axis=0))
    assert len(wireframe_for(object_model("soda_can")).symmetries) == 1


@pytest.mark.render
def test_a_start_turned_half_way_round_is_turned_back_by_the_print():
    # an initialiser may return the box turned half-way round its z axis (its edges look
    # the same); the printed lines tell the two apart; a start turned about x or y (on its
    # head) is refined as given
    seq = render_model_sequence(
        "rice_package", 3, 4, 0.5, 0.48, sweep_deg=5, occlusion=False, lighting_change=False
    )
    T_true = seq.T_cam_obj[1]
    frame = CameraFrame("standalone", seq.frames[1], seq.camera, np.eye(4), 0.0)
    for axis in range(3):
        S = np.eye(4)
        S[:3, :3] = np.diag([1.0 if i == axis else -1.0 for i in range(3)])
        turned = T_true @ S
        cases = ((True, 0.0), (False, 180.0)) if axis == 2 else ((True, 180.0),)
        for print_lines, expect_deg in cases:
            track = EdgeModelTracker(EdgeTrackerConfig(print_lines=print_lines)).start(
                frame, "rice_package", turned
            )
            assert track.status is TrackStatus.OK
            err = so3_log(T_true[:3, :3].T @ track.T_cam_obj[:3, :3])
            assert math.degrees(float(np.linalg.norm(err))) == pytest.approx(expect_deg, abs=2.0)


def test_bad_print_line_settings_are_named():
    for bad in (
        {"print_line_weight": -0.1},
        {"print_line_range_px": 0.0},
        {"min_print_turn_gain": 1.5},
    ):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            EdgeTrackerConfig(**bad)
