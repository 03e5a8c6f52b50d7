"""The one task interface: every mission is a Task, evaluated through it alone."""

from dataclasses import dataclass, fields
from typing import ClassVar

import pytest

from envs import evaluate as ev
from envs.episode import run_episode
from envs.tasks.base import EpisodeTask, Task, tasks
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


class CoinSim:
    """A stand-in simulation: time advances 0.5 s a step."""

    class config:  # noqa: N801 - as Simulation.config
        control_period = 0.5

    def __init__(self):
        self.time, self.closed, self.timing = 0.0, False, None

    def step(self, command):
        self.time += self.config.control_period
        return self.time

    def close(self):
        self.closed = True


class CoinEpisode:
    """Two steps; a success on seeds not divisible by 3."""

    modules = ()
    time_limit = 1.0

    def __init__(self, seed):
        self.seed, self.sim, self.obs, self.calls = seed, CoinSim(), 0.0, []

        class Mission:
            phase = type("Phase", (), {"name": "FLIP"})

            @staticmethod
            def step(obs):
                self.calls.append(("step", obs))
                return "command"

        self.mission = Mission()

    def done(self):
        return self.sim.time >= self.time_limit

    def before_step(self, obs):
        self.calls.append(("before", obs, self.sim.time))

    def after_step(self, obs):
        self.calls.append(("after", obs, self.sim.time))

    def record(self):
        ok = self.seed % 3 != 0
        return {"success": ok, "failure": None if ok else "tails", "failure_phase": None,
                "calls": len(self.calls)}  # fmt: skip

    def video_frame(self, obs):
        raise AssertionError("no video asked for")


@dataclass(frozen=True)
class CoinTask(EpisodeTask):
    mission: ClassVar[str] = "coin"
    servo_laws: ClassVar[tuple[str, ...]] = ()

    def check_perception(self, perception):
        return {"detector": perception}

    def prepare(self, perception, progress, report):
        return 0.0

    def episode(self, seed, perception, servo, watch):
        if seed == 4:
            raise RuntimeError("a coin on its edge")
        return CoinEpisode(seed)


def test_the_runner_steps_a_task_episode_mission_then_world_and_adds_the_common_fields():
    record = run_episode(CoinTask(), 2, "oracle")
    # two steps: mission on the observation, the task's side at its time, physics, after
    assert record["calls"] == 6 and record["seed"] == 2 and record["task"] == "coin"
    assert record["sim_time_s"] == 1.0 and record["wall_time_s"] >= 0.0
    assert set(record["wall_time_by_part_s"]) >= {"controller", "render", "physics", "other"}
    with pytest.raises(ConfigError, match="coin: a Rerun recording is made of fetch"):
        run_episode(CoinTask(), 2, "oracle", rerun="x.rrd")
    failed = CoinTask().run(4, "oracle")  # an episode that raises is a failed record
    assert failed["failure"] == "exception" and "on its edge" in failed["error"]
    assert failed["config"]["task"] == "coin"


def test_evaluate_runs_any_task_through_the_interface_alone(tmp_path, monkeypatch):
    """A task of one's own: evaluate needs nothing but the Task methods."""

    monkeypatch.setitem(ev.__dict__, "_local_results", lambda jobs, w: map(ev._run, jobs))
    summary = ev.evaluate(tmp_path, 6, 0, 1, perception="oracle", task=CoinTask(), progress=False)
    assert summary["mission"] == "coin" and summary["successes"] == 3
    assert summary["failures"] == {"tails": 2, "exception": 1}
    with pytest.raises(ConfigError, match="coin: no alignment law to choose"):
        ev.evaluate(tmp_path, 1, task=CoinTask(), servo="pbvs", progress=False)
    with pytest.raises(ConfigError, match="is not a task"):
        ev.evaluate(tmp_path, 1, task=object(), progress=False)
