"""The model-tracking experiment runs at its CI size and writes its tables."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.render
@pytest.mark.slow
def test_quick_run_writes_summary_basin_and_timings(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "experiments.model_tracking", "--quick", "--out", str(tmp_path)],
        check=True,
        timeout=600,
        cwd=ROOT,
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
    with open(tmp_path / "sequences.csv") as f:
        frames = list(csv.DictReader(f))
    free = [r for r in frames if r["occluder"] == "False"]
    assert len(free) == len(frames) / 2
    assert all(float(r["outline_hidden"]) == 0.0 for r in free)
    hidden = [float(r["outline_hidden"]) for r in frames if r["occluded"] == "True"]
    assert max(hidden) > 0.05 and all(0.0 <= h <= 1.0 for h in hidden)
    assert int(by_prop["rice_package"]["no_occluder_losses_near"]) == 0
