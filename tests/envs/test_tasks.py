"""The one task interface: every mission is a Task, evaluated through it alone."""

from dataclasses import fields

import pytest

from envs import evaluate as ev
from envs.tasks.base import Task, tasks
from servo.errors import ConfigError


def test_every_mission_is_a_task_named_as_on_the_command_line():
    from envs.cli import build_parser

    assert set(tasks()) == {"fetch", "align_track", "slip", "handover"}
    for name, cls in tasks().items():
        task = cls()
        assert isinstance(task, Task) and task.mission == name
        # a class constant, not a field: records' task_config and asdict() leave it out
        assert "mission" not in {f.name for f in fields(task)}
    help_text = build_parser().format_help()
    assert "scorecard" in help_text


def test_each_task_checks_its_own_perception_and_options():
    fetch, align, slip = (tasks()[m]() for m in ("fetch", "align_track", "slip"))
    assert set(fetch.check_perception("vision").values()) == {"vision"}
    # on the pedestal "vision" means the model tracker; the others stay oracles
    spec = align.check_perception("vision")
    assert spec["model_tracker"] == "vision" and spec["detector"] == "oracle"
    with pytest.raises(ConfigError, match="are oracles there"):
        slip.check_perception("tracker=vision")
    with pytest.raises(ConfigError, match="no alignment law to choose"):
        align.run(0, "oracle", servo="ibvs")
    assert align.prepare("vision", False, None) == 0.0


def test_evaluate_runs_any_task_through_the_interface_alone(tmp_path, monkeypatch):
    """A task of one's own: evaluate needs nothing but the Task methods."""
    from dataclasses import dataclass
    from typing import ClassVar

    @dataclass(frozen=True)
    class CoinTask:
        mission: ClassVar[str] = "coin"
        servo_laws: ClassVar[tuple[str, ...]] = ()

        def check_perception(self, perception):
            return {"detector": perception}

        def prepare(self, perception, progress, report):
            return 0.0

        def run(self, seed, perception, servo=None):
            ok = seed % 3 != 0
            return {"seed": seed, "success": ok, "failure": None if ok else "tails",
                    "failure_phase": None, "wall_time_s": 0.0, "sim_time_s": 1.0}  # fmt: skip

    monkeypatch.setitem(ev.__dict__, "_local_results", lambda jobs, w: map(ev._run, jobs))
    summary = ev.evaluate(tmp_path, 6, 0, 1, perception="oracle", task=CoinTask(), progress=False)
    assert summary["mission"] == "coin" and summary["successes"] == 4
    assert summary["failures"] == {"tails": 2}
    with pytest.raises(ConfigError, match="coin: no alignment law to choose"):
        ev.evaluate(tmp_path, 1, task=CoinTask(), servo="pbvs", progress=False)
    with pytest.raises(ConfigError, match="is not a task"):
        ev.evaluate(tmp_path, 1, task=object(), progress=False)
