"""The real ViSP tea box is tracked through its video from the PnP pose of its init points."""

from __future__ import annotations

import math

import cv2
import numpy as np

from experiments.common.teabox import TEABOX_CONFIG, TEABOX_INIT_PX, load_teabox
from servo.interfaces import CameraFrame, TrackStatus
from servo.pose import EdgeModelTracker


def test_real_teabox_is_tracked_through_all_39_frames(shared_data):
    data = shared_data("visp_teabox", "teabox.mp4").parent
    images, camera, model, T0 = load_teabox(data)
    assert len(images) == 39
    # the committed init points fit the model: PnP reprojection within 4 px
    init_obj = np.loadtxt(data / "teabox.init", skiprows=1, usecols=(0, 1, 2), max_rows=4)
    init_px = np.loadtxt(TEABOX_INIT_PX)
    reproj = camera.project(init_obj @ T0[:3, :3].T + T0[:3, 3])
    assert np.max(np.linalg.norm(reproj - init_px, axis=1)) < 4.0
    tracker = EdgeModelTracker(TEABOX_CONFIG, models={"teabox": model})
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
