"""Align and track [004 §5.4.1]: the task's motion and the closed loop on exact poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.episode import run_episode
from envs.tasks.align_track import AlignTrackTask, align_track_setup
from servo.errors import ConfigError


def test_motion_starts_from_rest_and_respects_the_speed_limits():
    task = AlignTrackTask()
    for seed in range(20):
        _, motion = align_track_setup(task, seed)
        speed, turn = motion.peak_speed()
        assert 0.5 * task.max_speed_m_s - 1e-9 <= speed <= task.max_speed_m_s + 1e-9
        assert 0.5 * task.max_turn_rad_s - 1e-9 <= turn <= task.max_turn_rad_s + 1e-9
        assert motion.pose(0.0) == motion.pose(task.still_s) == motion.start
        # numerically: no faster than the peak, and starting smoothly
        t = np.arange(task.still_s, task.still_s + task.move_s, 0.01)
        xy = np.array([motion.pose(s)[:2] for s in t])
        v = np.linalg.norm(np.diff(xy, axis=0), axis=1) / 0.01
        assert v.max() <= speed * 1.001 and v[0] < 0.05 * speed


def test_bad_task_is_named():
    with pytest.raises(ConfigError, match="unknown prop 'teapot'"):
        AlignTrackTask(prop="teapot")
    with pytest.raises(ConfigError, match="speeds"):
        AlignTrackTask(max_speed_m_s=1.0)


@pytest.mark.render
def test_feed_forward_keeps_the_pose_a_proportional_law_lags():
    with_ff = run_episode(AlignTrackTask(feed_forward=True), 0, "oracle")
    without = run_episode(AlignTrackTask(feed_forward=False), 0, "oracle")
    assert with_ff["converged_s"] is not None and with_ff["converged_s"] < 5.0
    assert with_ff["moving_within_share"] > 0.95
    assert with_ff["moving_p95_mm"] < 10.0 and with_ff["moving_p95_deg"] < 3.0
    # a proportional law lags a target moving at v by about v / K
    speed = with_ff["config"]["peak_speed_m_s"]
    lag_mm = 1000 * speed / 1.5
    assert without["moving_mean_mm"] > 0.3 * lag_mm
    assert without["moving_mean_mm"] > 3 * with_ff["moving_mean_mm"]
    assert math.isclose(with_ff["config"]["peak_speed_m_s"], without["config"]["peak_speed_m_s"])


def test_servo_eval_runs_align_track_with_the_fetch_record_format(tmp_path):
    from envs.evaluate import evaluate

    with pytest.raises(ConfigError, match="are oracles there"):  # found while it rests
        evaluate(
            tmp_path / "bad", 1, task=AlignTrackTask(), perception="detector=vision", progress=False
        )
    summary = evaluate(
        tmp_path / "run", 1, seed_start=7, task=AlignTrackTask(move_s=4.0), progress=False
    )
    assert summary["mission"] == "align_track" and summary["episodes"] == 1
    assert summary["successes"] == 1  # exact poses: converged and held
    import json

    record = json.loads((tmp_path / "run" / "episodes.jsonl").read_text().splitlines()[0])
    assert record["task"] == "align_track" and record["seed"] == 7
    assert record["moving_within_share"] > 0.9 and record["task_config"]["move_s"] == 4.0
