"""The real-video experiment: its harness scores a tracker that holds as holding, and
one that loses the target as lost, on the shared OTB data."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments.real_video import METHODS, ok_truthful, run_method
from servo.datasets import DataNotFoundError, data_path, load_otb, otb_scores

ROOT = Path(__file__).resolve().parents[2]


def deer(frames=40):
    try:
        return load_otb(data_path("otb", "deer"), width=320, max_frames=frames)
    except DataNotFoundError as exc:
        pytest.skip(f"real data: {exc}")


def test_a_status_that_says_ok_off_target_counts_against_it():
    centres = np.array([[5.0, 5.0], [5.0, 5.0], [50.0, 50.0]])
    boxes = np.array([[0, 0, 10, 10], [0, 0, 10, 10], [0, 0, 10, 10.0]])
    assert ok_truthful(boxes, np.array([True, True, True]), centres) == pytest.approx(2 / 3)
    assert ok_truthful(boxes, np.array([True, True, False]), centres) == 1.0


def test_csrt_holds_the_deer_and_the_scores_say_so():
    seq = deer()
    run = run_method("CSRT", seq.frames, seq.boxes[0])
    s = otb_scores(run["boxes"], seq.boxes)
    assert s["success"] > 0.9 and s["precision"] > 0.9
    # a tracker frozen on the first box loses the running deer
    frozen = otb_scores(np.repeat(seq.boxes[:1], len(seq.boxes), axis=0), seq.boxes)
    assert frozen["success"] < 0.3


@pytest.mark.slow
def test_quick_run_writes_the_table_curves_and_overlays(tmp_path):
    deer()
    subprocess.run(
        [sys.executable, "-m", "experiments.real_video", "--quick", "--starts", "2",
         "--out", str(tmp_path)],
        check=True, timeout=600, cwd=ROOT,
    )  # fmt: skip
    rows = list(csv.DictReader((tmp_path / "rows.csv").open()))
    assert {r["method"] for r in rows} == set(METHODS)
    assert all(0.0 <= float(r["success"]) <= 1.0 for r in rows)
    for r in rows:  # the success from each of the two starts, and their mean
        per_start = [float(v) for v in r["success_per_start"].split(" / ")]
        assert len(per_start) == 2 and per_start[0] == float(r["success"])
        assert float(r["success_mean_over_starts"]) == pytest.approx(np.mean(per_start), abs=1e-3)
    for name in ("success.png", "precision.png", "overlay_deer.png", "summary.md"):
        assert (tmp_path / name).stat().st_size > 500, name
    # the edge tracker on ViSP's videos (the first 40 frames, the tea box's 39): held in all
    visp = list(csv.DictReader((tmp_path / "visp_rows.csv").open()))
    assert {r["sequence"] for r in visp} == {"teabox", "cube", "lego-square"}
    assert len(visp) == 39 + 40 + 40 and all(r["status"] == "OK" for r in visp)
    assert (tmp_path / "visp_cube.png").stat().st_size > 500


# Response fusion's OTB success today (320 px wide, from the first frame's true box, with
# the correlation-filter cue): a change that keeps fewer frames than this less 0.05 on a
# sequence loses it. (The paper's four cues alone keep 0.197, 0.472 and 0.421.)
RF_SUCCESS = {"deer": 0.986, "tiger1": 0.938, "mountainbike": 0.996}


@pytest.mark.parametrize("name", sorted(RF_SUCCESS))
def test_response_fusion_keeps_what_it_keeps_today_on_real_video_and_its_ok_is_true(name):
    try:
        seq = load_otb(data_path("otb", name), width=320)
    except DataNotFoundError as exc:
        pytest.skip(f"real data: {exc}")
    run = run_method("RF", seq.frames, seq.boxes[0])
    assert otb_scores(run["boxes"], seq.boxes)["success"] >= RF_SUCCESS[name] - 0.05
    # of the frames it reports OK, the true centre lies inside the reported window in 95 %
    assert ok_truthful(run["boxes"], run["ok"], seq.centres) >= 0.95
