"""servo eval: records, resume, kills, Ctrl-C, errors, Ray, the baseline gate."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from envs import evaluate as ev
from envs.tasks.fetch import FetchTaskConfig


def fake_run(args):
    """A fast stand-in for an episode: success on even seeds; seed 3 raises."""
    from envs.episode import run_episode_safe

    task, seed, perception, servo = args
    if seed == 3:
        import envs.episode

        original = envs.episode.run_episode
        envs.episode.run_episode = lambda *a, **k: 1 / 0
        try:
            return run_episode_safe(task, seed, perception, servo)
        finally:
            envs.episode.run_episode = original
    return {
        "seed": seed,
        "success": seed % 2 == 0,
        "failure": None if seed % 2 == 0 else "timeout",
        "failure_phase": None if seed % 2 == 0 else "align",
        "wall_time_s": 0.01,
        "sim_time_s": 1.0,
    }


def test_an_episode_that_raises_is_recorded_and_the_others_finish(tmp_path, monkeypatch):
    monkeypatch.setattr(ev, "_run", fake_run)
    summary = ev.evaluate(tmp_path, 6, progress=False)
    records = ev.read_records(tmp_path / ev.RECORDS)
    assert sorted(r["seed"] for r in records) == list(range(6))
    crashed = next(r for r in records if r["seed"] == 3)
    assert crashed["failure"] == "exception" and "ZeroDivisionError" in crashed["traceback"]
    assert summary["episodes"] == 6 and summary["successes"] == 3
    assert summary["failures"] == {"exception": 1, "timeout": 2}
    lo, hi = summary["ci95"]
    assert lo < 0.5 < hi
    assert json.loads((tmp_path / ev.SUMMARY).read_text())["successes"] == 3
    assert (tmp_path / "outcomes.png").stat().st_size > 1000


def test_resume_skips_finished_seeds_and_drops_a_torn_line(tmp_path, monkeypatch):
    monkeypatch.setattr(ev, "_run", fake_run)
    ev.evaluate(tmp_path, 4, progress=False)
    path = tmp_path / ev.RECORDS
    with open(path, "ab") as f:
        f.write(b'{"seed": 4, "succ')  # killed in the middle of a write
    calls = []
    monkeypatch.setattr(ev, "_run", lambda a: calls.append(a[1]) or fake_run(a))
    summary = ev.evaluate(tmp_path, 8, progress=False)
    assert calls == [4, 5, 6, 7]
    seeds = [r["seed"] for r in ev.read_records(path)]
    assert sorted(seeds) == list(range(8)) and summary["episodes"] == 8


KILL_SCRIPT = textwrap.dedent("""
    import sys, time
    from envs import evaluate as ev

    def slow(args):
        time.sleep(0.3)
        return {"seed": args[1], "success": True, "failure": None, "failure_phase": None,
                "wall_time_s": 0.3, "sim_time_s": 1.0}

    ev._run = slow
    ev.evaluate(sys.argv[1], 40, progress=False)
""")


def test_killing_the_run_loses_no_finished_episode(tmp_path):
    out = tmp_path / "run"
    script = tmp_path / "kill_me.py"
    script.write_text(KILL_SCRIPT)
    proc = subprocess.Popen([sys.executable, str(script), str(out)])
    records = out / ev.RECORDS
    deadline = time.time() + 60
    while time.time() < deadline and (
        not records.exists() or records.read_bytes().count(b"\n") < 3
    ):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = ev.read_records(records)
    assert len(before) >= 3
    subprocess.run([sys.executable, str(script), str(out)], check=True, timeout=120)
    after = ev.read_records(records)
    seeds = [r["seed"] for r in after]
    assert sorted(seeds) == list(range(40))  # each seed exactly once
    assert [r["seed"] for r in after[: len(before)]] == [r["seed"] for r in before]


def test_baseline_gate(tmp_path):
    good = {"episodes": 100, "successes": 98}
    (tmp_path / "base.json").write_text(json.dumps(good))
    passed, _ = ev.baseline_gate({"episodes": 100, "successes": 98}, tmp_path / "base.json")
    assert passed
    passed, msg = ev.baseline_gate({"episodes": 100, "successes": 85}, tmp_path / "base.json")
    assert not passed and "REGRESSION" in msg
    # A small drop within noise passes.
    assert ev.baseline_gate({"episodes": 100, "successes": 96}, tmp_path / "base.json")[0]


def test_wilson_interval_known_values():
    lo, hi = ev.wilson_interval(98, 100)
    assert lo == pytest.approx(0.9300, abs=1e-3) and hi == pytest.approx(0.9945, abs=1e-3)
    assert ev.wilson_interval(0, 0) == (0.0, 1.0)


@pytest.mark.render
@pytest.mark.slow
def test_ray_and_local_give_the_same_outcomes(tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (pip install 'servo-testbed[ray]')")
    task = FetchTaskConfig()
    local = ev.evaluate(tmp_path / "local", 4, seed_start=200, workers=2, task=task, progress=False)
    remote = ev.evaluate(
        tmp_path / "ray", 4, seed_start=200, workers=2, backend="ray", task=task, progress=False
    )
    assert local["successes"] == 4  # the CI regression: 4 seeded episodes succeed
    assert remote["successes"] == local["successes"]

    def by_seed(d):
        return {r["seed"]: r for r in ev.read_records(Path(d) / ev.RECORDS)}

    a, b = by_seed(tmp_path / "local"), by_seed(tmp_path / "ray")
    assert set(a) == set(b) == {200, 201, 202, 203}
    for seed in a:
        for key in ("success", "failure", "phase_durations_s", "sim_time_s", "hold_time_s"):
            assert a[seed][key] == b[seed][key], (seed, key)


def test_unknown_servo_law_is_named(tmp_path):
    from servo.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown servo law 'vs'; laws: pbvs, ibvs"):
        ev.evaluate(tmp_path, episodes=1, servo="vs", progress=False)


def fast_run(args):
    """An episode that succeeds at once."""
    return {
        "seed": args[1],
        "success": True,
        "failure": None,
        "failure_phase": None,
        "wall_time_s": 0.01,
        "sim_time_s": 1.0,
    }


def test_ctrl_c_says_what_is_saved_exits_130_and_the_rerun_resumes(tmp_path, monkeypatch, capsys):
    from envs.cli import main

    def interrupted_at_3(args):
        if args[1] == 3:
            raise KeyboardInterrupt
        return fast_run(args)

    command = ["eval", "fetch", "--episodes", "6", "--workers", "1", "--no-progress"]
    command += ["--perception", "oracle"]
    command += ["--out", str(tmp_path)]
    monkeypatch.setattr(ev, "_run", interrupted_at_3)
    assert main(command) == 130
    err = capsys.readouterr().err
    assert "interrupted; 3 of 6 episodes are saved in" in err
    assert "rerun the same command to resume" in err and "Traceback" not in err
    assert [r["seed"] for r in ev.read_records(tmp_path / ev.RECORDS)] == [0, 1, 2]

    calls = []
    monkeypatch.setattr(ev, "_run", lambda a: calls.append(a[1]) or fast_run(a))
    assert main(command) == 0
    assert "found 3 of the 6 episodes, running the other 3" in capsys.readouterr().err
    assert calls == [3, 4, 5]
    assert sorted(r["seed"] for r in ev.read_records(tmp_path / ev.RECORDS)) == list(range(6))


SIGINT_SCRIPT = textwrap.dedent("""
    import signal, sys, time
    from envs import evaluate as ev
    from envs.cli import main

    # Python's own Ctrl-C handler, even where the test runner was started with SIGINT ignored
    signal.signal(signal.SIGINT, signal.default_int_handler)

    def slow(args):
        time.sleep(0.2)
        return {"seed": args[1], "success": True, "failure": None, "failure_phase": None,
                "wall_time_s": 0.2, "sim_time_s": 1.0}

    ev._run = slow
    sys.exit(main(["eval", "fetch", "--episodes", "40", "--workers", "1", "--perception", "oracle",
                   "--out", sys.argv[1]]))
""")


def test_sigint_in_servo_eval_prints_no_traceback(tmp_path):
    out = tmp_path / "run"
    script = tmp_path / "interrupt_me.py"
    script.write_text(SIGINT_SCRIPT)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(out)], stderr=subprocess.PIPE, text=True
    )
    records = out / ev.RECORDS
    deadline = time.time() + 60
    while time.time() < deadline and (
        not records.exists() or records.read_bytes().count(b"\n") < 3
    ):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    saved = len(ev.read_records(records))
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert f"interrupted; {saved} of 40 episodes are saved in {records}" in err, err


def test_a_negative_seed_start_is_refused_before_any_episode(tmp_path, monkeypatch):
    from servo.errors import ConfigError

    monkeypatch.setattr(ev, "_run", lambda a: pytest.fail("an episode ran"))
    with pytest.raises(ConfigError, match="seed_start must be an integer >= 0, got -1"):
        ev.evaluate(tmp_path, episodes=2, seed_start=-1, progress=False)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "not found"),
        ("{", "is not JSON"),
        ('{"episodes": 10}', "has no 'successes'"),
        ('{"episodes": 0, "successes": 0}', "episodes >= 1"),
        ('{"episodes": 10, "successes": true}', "expected integers"),
    ],
)
def test_a_missing_or_malformed_baseline_is_named(tmp_path, content, message):
    from servo.errors import ConfigError

    path = tmp_path / "summary.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ConfigError, match=message):
        ev.baseline_gate({"episodes": 10, "successes": 10}, path)


def test_a_handover_summary_gives_the_closest_approach_contacts_and_the_release():
    def record(seed, closest, contacts, gap, success):
        return {
            "seed": seed,
            "success": success,
            "failure": None if success else "robot_person_contact",
            "wall_time_s": 1.0,
            "closest_base_to_person_m": closest,
            "robot_person_contacts": contacts,
            "release_gap_m": gap,
            "reach_to_release_s": 10.0 + seed,
            "palm_error_median_m": 0.0,
            "human_tracker_rate_hz": 25.0,
        }

    records = [record(0, 0.52, 0, 0.01, True), record(1, 0.47, 3, None, False),
               record(2, 0.61, 0, 0.03, True)]  # fmt: skip
    h = ev.summarise(records)["handover"]
    assert h["closest_base_to_person_m"] == 0.47  # the worst episode's, not a median
    assert h["episodes_with_contact"] == 1
    assert h["release_gap_m_median"] == pytest.approx(0.02)  # over the episodes that let go
    assert h["release_gap_m_max"] == 0.03
    assert h["reach_to_release_s_median"] == 11.0
    text = ev.format_summary(ev.summarise(records))
    assert "47.0 cm" in text and "1 episodes with a robot-person contact" in text
