"""The model-tracking experiment: the real ViSP tea box is tracked through its video."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from servo.interfaces import CameraFrame, TrackStatus
from servo.pose import EdgeModelTracker

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "visp_teabox"


@pytest.mark.skipif(not (DATA / "teabox.mp4").is_file(), reason=f"{DATA} is not present")
def test_real_teabox_is_tracked_through_all_39_frames(experiment):
    mt = experiment("model_tracking")
    images, camera, model, T0 = mt.load_teabox()
    assert len(images) == 39
    # the committed init points fit the model: PnP reprojection within 4 px
    init_obj = np.loadtxt(DATA / "teabox.init", skiprows=1, usecols=(0, 1, 2), max_rows=4)
    init_px = np.loadtxt(mt.TEABOX_INIT_PX)
    reproj = camera.project(init_obj @ T0[:3, :3].T + T0[:3, 3])
    assert np.max(np.linalg.norm(reproj - init_px, axis=1)) < 4.0
    tracker = EdgeModelTracker(mt.TEABOX_CONFIG, models={"teabox": model})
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


@pytest.mark.render
@pytest.mark.slow
def test_quick_run_writes_summary_basin_and_timings(tmp_path):
    import subprocess
    import sys

    subprocess.run(
        [
            sys.executable,
            str(ROOT / "experiments" / "model_tracking.py"),
            "--quick",
            "--out",
            str(tmp_path),
        ],
        check=True,
        timeout=600,
    )
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    header = rows[0].split(",")
    by_prop = {r.split(",")[0]: dict(zip(header, r.split(","), strict=True)) for r in rows[1:]}
    assert set(by_prop) == {"rice_package", "soda_can"}
    # the box is tracked within a few per cent of the distance and a few degrees
    assert float(by_prop["rice_package"]["median_t_pct"]) < 2.0
    assert float(by_prop["rice_package"]["median_r_deg"]) < 3.0
    for name in ("basin.md", "basin.png", "timings.md", "sequences.csv", "teabox.md"):
        assert (tmp_path / name).is_file()
    # each sequence also ran without its occluder; the hidden share is ground truth
    import csv

    with open(tmp_path / "sequences.csv") as f:
        frames = list(csv.DictReader(f))
    free = [r for r in frames if r["occluder"] == "False"]
    assert len(free) == len(frames) / 2
    assert all(float(r["outline_hidden"]) == 0.0 for r in free)
    hidden = [float(r["outline_hidden"]) for r in frames if r["occluded"] == "True"]
    assert max(hidden) > 0.05 and all(0.0 <= h <= 1.0 for h in hidden)
    assert int(by_prop["rice_package"]["no_occluder_losses_near"]) == 0
