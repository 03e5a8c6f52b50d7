"""ViSP's real videos are tracked through from the PnP pose of their init points."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from experiments.common.visp_tracking import (
    TEABOX_INIT_PX,
    VISP_CONFIG,
    load_visp,
    track_visp,
)
from servo.interfaces import CameraFrame, TrackStatus
from servo.pose import EdgeModelTracker


def test_real_teabox_is_tracked_through_all_39_frames(shared_data):
    data = shared_data("visp_teabox", "teabox.mp4").parent
    seq = load_visp(data)
    images, camera, model, T0 = seq.images, seq.camera, seq.model, seq.T0_cam_obj
    assert len(images) == 39
    # the committed init points fit the model: PnP reprojection within 4 px
    init_obj = np.loadtxt(data / "teabox.init", skiprows=1, usecols=(0, 1, 2), max_rows=4)
    init_px = np.loadtxt(TEABOX_INIT_PX)
    reproj = camera.project(init_obj @ T0[:3, :3].T + T0[:3, 3])
    assert np.max(np.linalg.norm(reproj - init_px, axis=1)) < 4.0
    tracker = EdgeModelTracker(VISP_CONFIG, models={"teabox": model})
    for k, img in enumerate(images):
        f = CameraFrame("cam", img, camera, np.eye(4), 0.04 * k)
        track = tracker.start(f, "teabox", T0) if k == 0 else tracker.update(f)
        m = tracker.last
        assert track.status is TrackStatus.OK, f"lost in frame {k}"
        assert m.match_share > 0.5, f"frame {k}: only {m.match_share:.0%} of the nodes match"
        matched = np.abs(m.fit.residuals[m.fit.weights > 0.5])
        assert matched.mean() < 1.5, f"frame {k}: model {matched.mean():.2f} px off the edges"
    # where the model says the box is, the image has its outline: a strong
    # gradient under the projected visible edges of the last frame
    grey = cv2.cvtColor(images[-1], cv2.COLOR_RGB2GRAY).astype(np.float32)
    mag = cv2.magnitude(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    mag = cv2.dilate(mag, np.ones((3, 3), np.uint8))
    from servo.pose.nodes import project_nodes

    on = project_nodes(model, track.T_cam_obj, camera, 2.0, math.radians(80)).pixels
    shifted = on + np.array([25.0, 0.0])  # the same outline 25 px to the side
    inside = camera.in_image(shifted, 2)
    at = lambda p: mag[np.rint(p[:, 1]).astype(int), np.rint(p[:, 0]).astype(int)]  # noqa: E731
    assert np.median(at(on[inside])) > 3 * np.median(at(shifted[inside]))


@pytest.mark.parametrize(
    "folder, frames",
    [("visp_cube", 261), ("visp_lego_square", 99)],
)
def test_real_cube_and_lego_square_are_held_to_the_end(shared_data, folder, frames):
    """ViSP's hand-moved cube and Lego square, tracked from the committed init points: OK
    in every frame (a lost track would be LOST, not OK), the matched nodes on the image's
    edges, the edges' directions agreeing with the image's gradient, and at the end the
    model's outline where the image's edges are (against the same outline 20 px aside)."""
    seq = load_visp(
        shared_data(folder, f"{folder.removeprefix('visp_').replace('_', '-')}.mp4").parent
    )
    assert len(seq.images) == frames
    rows, poses, _ = track_visp(seq)
    assert [r["frame"] for r in rows if r["status"] != "OK"] == []
    assert max(r["edge_distance_px"] for r in rows) < 1.5
    assert np.median([r["projection_error_deg"] for r in rows]) < 20.0
    grey = cv2.cvtColor(seq.images[-1], cv2.COLOR_RGB2GRAY).astype(np.float32)
    mag = cv2.magnitude(cv2.Sobel(grey, cv2.CV_32F, 1, 0), cv2.Sobel(grey, cv2.CV_32F, 0, 1))
    mag = cv2.dilate(mag, np.ones((3, 3), np.uint8))
    from servo.pose.nodes import project_nodes

    on = project_nodes(seq.model, poses[-1], seq.camera, 2.0, math.radians(80)).pixels
    shifted = on + np.array([20.0, 0.0])
    inside = seq.camera.in_image(shifted, 2) & seq.camera.in_image(on, 2)
    at = lambda p: mag[np.rint(p[:, 1]).astype(int), np.rint(p[:, 0]).astype(int)]  # noqa: E731
    assert np.median(at(on[inside])) > 2 * np.median(at(shifted[inside]))
