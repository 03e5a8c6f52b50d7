"""The scorecard: every row evaluated on the same seeds, its tables from the records."""

import json

import pytest

from envs import evaluate as ev
from envs import scorecard as sc


def fake_run(args):
    """A fetch record without the simulator: the model tracker in vision fails on odd seeds."""
    task, seed, perception, servo = args
    fails = "model_tracker=vision" in perception or perception == "vision"
    fails = fails and seed % 2 == 1
    return {
        "seed": seed,
        "success": not fails,
        "failure": "model_track_lost" if fails else None,
        "failure_phase": "align" if fails else None,
        "wall_time_s": 1.0 + (perception != "oracle"),
        "sim_time_s": 20.0,
        "object_pose_error_m": 0.0 if perception == "oracle" else 0.002,
        "object_pose_error_deg": 0.0 if perception == "oracle" else 0.5,
        "config": {"perception": perception},
    }


@pytest.fixture
def no_simulator(monkeypatch):
    monkeypatch.setattr(ev, "_run", fake_run)
    from envs.tasks.fetch import FetchTaskConfig

    monkeypatch.setattr(FetchTaskConfig, "prepare", lambda self, *a: 0.0)


def test_every_row_runs_on_the_same_seeds_and_the_tables_follow_the_records(tmp_path, no_simulator):
    summaries = sc.scorecard(tmp_path, episodes=6, seed_start=40, workers=1, progress=False)
    assert list(summaries) == list(sc.ROWS)
    for row, perception in sc.ROWS.items():
        s = summaries[row]
        assert s["seeds"] == list(range(40, 46)) and s["perception"] == perception
        expected = 3 if perception in ("vision", "model_tracker=vision") else 6
        assert s["successes"] == expected, row
    text = (tmp_path / "scorecard.md").read_text()
    assert "seeds 40–45" in text
    lines = {line.split(" (`")[0].strip("| "): line for line in text.splitlines() if "(`" in line}
    assert "3 of 6" in lines["all vision"] and "model_track_lost 3" in lines["all vision"]
    assert "6 of 6" in lines["all oracle"] and "| none |" in lines["all oracle"]
    assert "2.0 mm / 0.50°" in lines["2-D tracker alone in vision"]
    assert (tmp_path / "scorecard.png").stat().st_size > 1000
    # every module's own figure is listed with its command and page
    for _module, _, _, command, page in sc.MODULE_FIGURES:
        assert command in text and f"]({page})" in text


def test_a_rerun_resumes_every_row(tmp_path, no_simulator, monkeypatch):
    sc.scorecard(tmp_path, episodes=3, seed_start=0, workers=1, progress=False)
    calls = []
    monkeypatch.setattr(ev, "_run", lambda a: calls.append(a) or fake_run(a))
    sc.scorecard(tmp_path, episodes=4, seed_start=0, workers=1, progress=False)
    assert sorted({a[1] for a in calls}) == [3] and len(calls) == len(sc.ROWS)
    for perception in sc.ROWS.values():
        folder = tmp_path / perception.replace("=", "_")
        seeds = [json.loads(line)["seed"] for line in (folder / ev.RECORDS).open()]
        assert sorted(seeds) == [0, 1, 2, 3]
