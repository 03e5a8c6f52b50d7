"""CI's regression of the whole system: a few all-vision fetch episodes against the
committed baseline (the scorecard's all-vision row), through ``servo eval`` as a user
runs it. Ten episodes catch a collapse (against the baseline's 97 of 100 the gate fails
at 8 of 10 or fewer), not a few points: the scorecard measures those."""

from pathlib import Path

import pytest

from envs.cli import main

BASELINE = Path(__file__).resolve().parents[1] / "baselines" / "fetch_vision.json"
REGRESSION_SEEDS = 20_000  # never used to choose a setting


@pytest.mark.render
@pytest.mark.slow
def test_all_vision_fetch_holds_its_baseline(tmp_path, capsys):
    command = ["eval", "fetch", "--episodes", "10", "--seed-start", str(REGRESSION_SEEDS)]
    command += ["--workers", "2", "--no-progress", "--out", str(tmp_path / "run")]
    command += ["--baseline", str(BASELINE)]  # vision is the default perception
    status = main(command)
    out = capsys.readouterr().out
    assert status == 0, out
    assert "ok: success" in out
