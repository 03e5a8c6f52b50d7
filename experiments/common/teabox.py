"""ViSP's tea box: a real 640 x 480 video of a textured box, tracked by the edge model tracker.

Its data (``visp_teabox``: ``teabox.cao``, ``teabox.init``, ``teabox.mp4``) are in the
data folder (``servo.datasets.data_path``); the image positions of its 4 init points are
committed (``tests/data/visp_teabox_init_px.txt``).
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from servo.datasets import pose_from_points, read_init_points, read_video, read_visp_camera
from servo.interfaces import CameraFrame, TrackStatus
from servo.pose import EdgeModelTracker, EdgeTrackerConfig, load_cao
from servo.pose.nodes import project_nodes

TEABOX_INIT_PX = Path(__file__).resolve().parents[2] / "tests" / "data" / "visp_teabox_init_px.txt"
# 640 x 480 video: nodes every 5 px (ViSP's sample step is 4), search up to 20 px
TEABOX_CONFIG = EdgeTrackerConfig(node_spacing_px=5.0, range_px_m=4.0, max_range_px=20)


def load_teabox(data: Path):
    """The tea box in the folder ``data``: (images (N, 480, 640, 3) RGB, camera, wire-frame,
    T_cam_obj of frame 0 from PnP)."""
    model = load_cao(data / "teabox.cao")
    images = read_video(data / "teabox.mp4")
    h, w = images.shape[1:3]
    camera = read_visp_camera(data / "teabox.xml", w, h)
    T0 = pose_from_points(
        read_init_points(data / "teabox.init"), np.loadtxt(TEABOX_INIT_PX), camera
    )
    return images, camera, model, T0


def teabox(out: Path, data: Path | None) -> str:
    """Track the real tea-box video from the PnP pose of its 4 init points.

    Per frame: status, node count, match share and the mean |distance| [px]
    of matched nodes to the image edge they found; teabox.png overlays the
    model's visible edges on the first, middle and last frames.
    """
    if data is None or not (data / "teabox.mp4").is_file():
        text = f"skipped: {data or 'visp_teabox'} is not present\n"
        (out / "teabox.md").write_text(text)
        return text
    images, camera, model, T0 = load_teabox(data)
    tracker = EdgeModelTracker(TEABOX_CONFIG, models={"teabox": model})
    lines = [
        "# ViSP tea box (real video, 640 x 480, 39 frames)",
        "",
        "| frame | status | nodes | match share | mean d of matched nodes [px] |",
        "|---|---|---|---|---|",
    ]
    overlays, tracked, mean_d = [], 0, []
    for k, img in enumerate(images):
        f = CameraFrame("cam", img, camera, np.eye(4), 0.04 * k)
        track = tracker.start(f, "teabox", T0) if k == 0 else tracker.update(f)
        m = tracker.last
        tracked += track.status is TrackStatus.OK
        ok = m.fit is not None
        d = float(np.abs(m.fit.residuals[m.fit.weights > 0.5]).mean()) if ok else float("nan")
        mean_d.append(d)
        lines.append(
            f"| {k} | {track.status.name} | {len(m.nodes.pixels)} | {m.match_share:.2f} | {d:.2f} |"
        )
        if k in (0, len(images) // 2, len(images) - 1):
            o = img.copy()
            n = project_nodes(model, track.T_cam_obj, camera, 1.0, math.radians(80))
            for p in n.pixels.astype(int):
                cv2.circle(o, tuple(p), 1, (255, 0, 0), -1)
            overlays.append(o)
    lines += [
        "",
        f"tracked (OK) in {tracked} of {len(images)} frames; "
        f"mean edge distance of matched nodes: median {np.nanmedian(mean_d):.2f} px, "
        f"max {np.nanmax(mean_d):.2f} px",
    ]
    cv2.imwrite(str(out / "teabox.png"), cv2.cvtColor(np.hstack(overlays), cv2.COLOR_RGB2BGR))
    text = "\n".join(lines) + "\n"
    (out / "teabox.md").write_text(text)
    return text
