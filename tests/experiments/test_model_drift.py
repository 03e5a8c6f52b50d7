"""The injected-drift experiment: how a case is judged, and its CI-size run."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from experiments.model_drift import judge, motion_blur, offset_pose

ROOT = Path(__file__).resolve().parents[2]


def rows(statuses: str, wrongs: str) -> list[dict]:
    """One row per frame from the injection on: O/L status, w (wrong) or . (right)."""
    return [
        {"after": k, "ok": s == "O", "wrong": w == "w"}
        for k, (s, w) in enumerate(zip(statuses, wrongs, strict=True))
    ]


def test_a_case_is_caught_unless_a_wrong_pose_is_reported_ok_after_five_frames():
    lost_at_once = judge(rows("LLLLLLLLLL", "wwwwwwwwww"))
    assert lost_at_once["caught"] and lost_at_once["lost_in_time"]
    assert lost_at_once["first_lost"] == 0 and not lost_at_once["recovered"]  # lost, not back
    ok_but_wrong = judge(rows("OOOOOOOOLL", "wwwwwwwwww"))  # lost only at the 8th frame
    assert not ok_but_wrong["caught"] and not ok_but_wrong["lost_in_time"]
    back_to_truth = judge(rows("OOOOOOOOOO", "wwww......"))  # right again by the 5th
    assert back_to_truth["caught"] and back_to_truth["recovered"]
    lost_then_wrong_again = judge(rows("LLOOOOOOOO", "wwwwwwwwww"))
    assert lost_then_wrong_again["lost_in_time"] and not lost_then_wrong_again["caught"]


def test_the_injections_are_what_they_say():
    rng = np.random.default_rng(3)
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.5]
    for _ in range(20):
        P = offset_pose(T, rng)
        d = np.linalg.norm(P[:3, 3] - T[:3, 3])
        angle = np.degrees(np.arccos(np.clip((np.trace(T[:3, :3].T @ P[:3, :3]) - 1) / 2, -1, 1)))
        assert 0.03 - 1e-9 <= d <= 0.06 + 0.06 * np.radians(40) and 15 - 1e-6 <= angle <= 40 + 1e-6
    image = np.zeros((40, 40, 3), np.uint8)
    image[:, 20:] = 200
    blurred = motion_blur(image, 9, 0.0)  # along the rows: the step spreads over 9 px
    row = blurred[20, :, 0].astype(int)
    assert row[10] == 0 and row[30] == 200 and 0 < row[20] < 200
    assert np.array_equal(motion_blur(image, 9, np.pi / 2)[5:35], image[5:35])  # along it


@pytest.mark.render
@pytest.mark.slow
def test_quick_run_catches_most_drift_and_its_ok_frames_are_right_close_up(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "experiments.model_drift", "--quick", "--out", str(tmp_path)],
        check=True,
        timeout=600,
        cwd=ROOT,
    )
    summary = {r["kind"]: r for r in csv.DictReader((tmp_path / "drift.csv").open())}
    assert int(summary["all"]["cases"]) == 2 * 3 * 3
    assert int(summary["start"]["drifted"]) == 6  # the wrong starts are wrong
    assert float(summary["all"]["lost_within_5"]) >= 0.8
    precision = list(csv.DictReader((tmp_path / "ok_precision.csv").open()))
    clean_near = next(r for r in precision if r["frames"] == "clean" and r["distances"] != "all")
    assert int(clean_near["reported_ok"]) > 20
    assert float(clean_near["share_wrong"]) <= 0.02
