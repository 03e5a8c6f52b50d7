"""ViSP's real model-tracking videos (tea box, cube, Lego square) tracked by the edge tracker.

Each folder of the data (``servo.datasets.data_path``) holds ``NAME.cao``, ``.init``,
``.xml`` and ``.mp4``; the image positions of the init points in frame 0 are committed
(``tests/data/<folder>_init_px.txt``) and the parts the Lego model loads too
(``tests/data/lego_parts``). The videos have no ground-truth poses: a run is judged by
its status, the share of model nodes that match an image edge, the matched nodes'
distance to it and the projection error, and by the overlays.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import cv2
import numpy as np

from servo.datasets import VispSequence, load_visp_sequence
from servo.interfaces import CameraFrame
from servo.pose import EdgeModelTracker, EdgeTrackerConfig
from servo.pose.nodes import project_nodes

TEST_DATA = Path(__file__).resolve().parents[2] / "tests" / "data"
TEABOX_INIT_PX = TEST_DATA / "visp_teabox_init_px.txt"
VISP_SEQUENCES = ("visp_teabox", "visp_cube", "visp_lego_square")
# 640 x 480 videos: nodes every 5 px (ViSP's sample step is 4), search up to 20 px
VISP_CONFIG = EdgeTrackerConfig(node_spacing_px=5.0, range_px_m=4.0, max_range_px=20)


def load_visp(folder: Path, max_frames: int | None = None) -> VispSequence:
    """The ViSP sequence in ``folder`` with its committed init points (see the module)."""
    folder = Path(folder)
    return load_visp_sequence(
        folder, TEST_DATA / f"{folder.name}_init_px.txt", parts_dir=TEST_DATA, max_frames=max_frames
    )


def track_visp(seq: VispSequence, config: EdgeTrackerConfig = VISP_CONFIG):
    """Per-frame rows of the tracker on ``seq`` started from its PnP pose, the pose per
    frame (N, 4, 4) and the wall time per update [s] (M,)."""
    tracker = EdgeModelTracker(config, models={seq.name: seq.model})
    rows, poses, times = [], [], []
    for k, img in enumerate(seq.images):
        f = CameraFrame("cam", img, seq.camera, np.eye(4), 0.04 * k)
        t0 = time.perf_counter()
        track = tracker.start(f, seq.name, seq.T0_cam_obj) if k == 0 else tracker.update(f)
        if k:
            times.append(time.perf_counter() - t0)
        m = tracker.last
        matched = m.fit is not None and bool((m.fit.weights > 0.5).any())
        rows.append(
            {
                "sequence": seq.name,
                "frame": k,
                "status": track.status.name,
                "nodes": len(m.nodes.pixels),
                "match_share": round(m.match_share, 3),
                "edge_distance_px": round(
                    float(np.abs(m.fit.residuals[m.fit.weights > 0.5]).mean()), 3
                )
                if matched
                else None,
                "projection_error_deg": round(m.projection_error_deg, 2),
            }
        )
        poses.append(track.T_cam_obj)
    return rows, np.array(poses), np.array(times)


def visp_summary(seq: VispSequence, rows: list[dict], times: np.ndarray) -> dict:
    """One sequence's line: frames, OK frames, first LOST, medians of the health figures."""
    ok = [r for r in rows if r["status"] == "OK"]
    lost = [r["frame"] for r in rows if r["status"] != "OK"]
    d = [r["edge_distance_px"] for r in ok if r["edge_distance_px"] is not None]
    return {
        "sequence": seq.name,
        "frames": len(rows),
        "ok_frames": len(ok),
        "first_lost": lost[0] if lost else None,
        "median_match_share": round(float(np.median([r["match_share"] for r in ok])), 3)
        if ok
        else None,
        "median_edge_distance_px": round(float(np.median(d)), 2) if d else None,
        "max_edge_distance_px": round(float(np.max(d)), 2) if d else None,
        "median_projection_error_deg": round(
            float(np.median([r["projection_error_deg"] for r in ok])), 1
        )
        if ok
        else None,
        "ms_per_frame": round(float(np.median(times)) * 1000, 1) if len(times) else None,
    }


def overlay_visp(seq: VispSequence, rows, poses, path: Path, count: int = 4) -> None:
    """``count`` frames spread over the sequence with the model's visible edges drawn at
    the tracked pose (green OK, red LOST), side by side at half size."""
    panels = []
    for k in np.linspace(0, len(seq.images) - 1, count).round().astype(int):
        img = seq.images[k].copy()
        colour = (0, 255, 0) if rows[k]["status"] == "OK" else (255, 0, 0)
        nodes = project_nodes(seq.model, poses[k], seq.camera, 1.0, math.radians(80))
        for p in nodes.pixels.astype(int):
            cv2.circle(img, tuple(p), 1, colour, -1)
        panels.append(cv2.resize(img, (img.shape[1] // 2, img.shape[0] // 2)))
    cv2.imwrite(str(path), cv2.cvtColor(np.hstack(panels), cv2.COLOR_RGB2BGR))


def teabox(out: Path, data: Path | None) -> str:
    """Track the real tea-box video; write teabox.md (per frame) and teabox.png."""
    if data is None or not (data / "teabox.mp4").is_file():
        text = f"skipped: {data or 'visp_teabox'} is not present\n"
        (out / "teabox.md").write_text(text)
        return text
    seq = load_visp(data)
    rows, poses, times = track_visp(seq)
    lines = [
        f"# ViSP tea box (real video, 640 x 480, {len(rows)} frames)",
        "",
        "| frame | status | nodes | match share | mean d of matched nodes [px] |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['frame']} | {r['status']} | {r['nodes']} | {r['match_share']:.2f} "
        f"| {r['edge_distance_px'] if r['edge_distance_px'] is not None else 'nan'} |"
        for r in rows
    ]
    s = visp_summary(seq, rows, times)
    lines += [
        "",
        f"tracked (OK) in {s['ok_frames']} of {s['frames']} frames; mean edge distance of "
        f"matched nodes: median {s['median_edge_distance_px']} px, "
        f"max {s['max_edge_distance_px']} px",
    ]
    overlay_visp(seq, rows, poses, out / "teabox.png", count=3)
    text = "\n".join(lines) + "\n"
    (out / "teabox.md").write_text(text)
    return text
