"""The plug-in example: OpenCV's CSRT as the 2-D tracker, alone and under ``servo eval``."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame, Detection, Tracker2D, TrackStatus
from servo.perception import plugin_module

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "csrt_tracker.py"
FACTORY = f"{EXAMPLE}:make_tracker"


def _frame(centre_uv: np.ndarray, t: float) -> CameraFrame:
    """A 160x120 grey frame with a textured 24x24 square centred at centre_uv [px]."""
    rng = np.random.default_rng(0)
    image = np.full((120, 160, 3), 90, np.uint8)
    patch = rng.integers(0, 255, (24, 24, 3), dtype=np.uint8)
    u0, v0 = (np.round(centre_uv) - 12).astype(int)
    image[v0 : v0 + 24, u0 : u0 + 24] = patch
    return CameraFrame("hand", image, CameraModel.from_fovy(1.0, 160, 120), np.eye(4), t)


def test_the_example_is_a_tracker2d_that_follows_a_moving_patch():
    tracker = plugin_module("tracker", FACTORY)
    assert isinstance(tracker, Tracker2D)
    start = np.array([50.0, 60.0])
    track = tracker.start(_frame(start, 0.0), Detection("box", (38.0, 48.0, 24.0, 24.0), 2.0))
    assert np.allclose(track.position, start, atol=0.5)
    for k in range(1, 30):
        truth = start + [2.0 * k, 0.5 * k]  # 2 px/frame right, 0.5 down
        track = tracker.update(_frame(truth, 0.04 * k))
        assert track.status is TrackStatus.OK
        assert np.linalg.norm(track.position - truth) < 3.0, (k, track.position, truth)
    assert np.allclose(track.velocity, [2.0, 0.5], atol=1.5)


@pytest.mark.render
@pytest.mark.slow
def test_servo_eval_runs_a_fetch_with_the_csrt_example_from_the_command_line(tmp_path):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "envs.cli", "eval", "fetch", "--episodes", "1"]
    command += ["--seed-start", "100", "--workers", "1", "--no-progress", "--out", str(out)]
    command += ["--perception", f"tracker={FACTORY}"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    (record,) = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert record["config"]["perception"] == f"tracker={FACTORY}"
    assert record["success"], record
    assert record["phase_durations_s"]["transport"] > 1.0  # it drove on the CSRT track
