"""The real-video experiment: its harness scores a tracker that holds as holding, and
one that loses the target as lost, on the shared OTB data."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments.real_video import ok_truthful, run_method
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
        [sys.executable, "-m", "experiments.real_video", "--quick", "--out", str(tmp_path)],
        check=True, timeout=600, cwd=ROOT,
    )  # fmt: skip
    rows = list(csv.DictReader((tmp_path / "rows.csv").open()))
    assert {r["method"] for r in rows} == {"RF", "AF", "CSRT", "KCF", "MIL"}
    assert all(0.0 <= float(r["success"]) <= 1.0 for r in rows)
    for name in ("success.png", "precision.png", "overlay_deer.png", "summary.md"):
        assert (tmp_path / name).stat().st_size > 500, name
    # the edge tracker on ViSP's videos (the first 40 frames, the tea box's 39): held in all
    visp = list(csv.DictReader((tmp_path / "visp_rows.csv").open()))
    assert {r["sequence"] for r in visp} == {"teabox", "cube", "lego-square"}
    assert len(visp) == 39 + 40 + 40 and all(r["status"] == "OK" for r in visp)
    assert (tmp_path / "visp_cube.png").stat().st_size > 500


# Response fusion's OTB success today (320 px wide, from the first frame's true box):
# a change that keeps fewer frames than this less 0.05 on a sequence loses it.
RF_SUCCESS = {"deer": 0.197, "tiger1": 0.472, "mountainbike": 0.421}


@pytest.mark.parametrize("name", sorted(RF_SUCCESS))
def test_response_fusion_keeps_what_it_keeps_today_on_real_video(name):
    try:
        seq = load_otb(data_path("otb", name), width=320)
    except DataNotFoundError as exc:
        pytest.skip(f"real data: {exc}")
    run = run_method("RF", seq.frames, seq.boxes[0])
    assert otb_scores(run["boxes"], seq.boxes)["success"] >= RF_SUCCESS[name] - 0.05
