"""The fetch mission end to end with oracle perception: the CI regression."""

import pytest

from envs.episode import parse_perception, run_episode
from envs.tasks.fetch import FetchTaskConfig, fetch_scene
from servo.errors import ConfigError

pytestmark = [pytest.mark.render, pytest.mark.slow]


def test_fetch_scenes_follow_the_task_and_the_seed():
    task = FetchTaskConfig()
    a, b = fetch_scene(task, 5), fetch_scene(task, 5)
    assert a == b and fetch_scene(task, 6) != a
    for seed in range(20):
        s = fetch_scene(task, seed)
        assert s.props[0].name == "rice_package" and 3 <= len(s.props) <= 5
        x0, y0, _ = s.robot_start
        assert 1.5 <= (2.6 - 0.4) - x0 <= 3.0


def test_perception_specs():
    assert set(parse_perception("oracle").values()) == {"oracle"}
    spec = parse_perception("tracker=vision,pose_init=oracle")
    assert spec["tracker"] == "vision" and spec["detector"] == "oracle"
    with pytest.raises(ConfigError, match="unknown perception module 'eyes'"):
        parse_perception("eyes=vision")
    with pytest.raises(ConfigError, match="MODULE=SOURCE"):
        parse_perception("oracle,vision")


@pytest.mark.parametrize("seed", [100, 101, 102])
def test_seeded_fetch_episodes_succeed(seed):
    record = run_episode(FetchTaskConfig(), seed, "oracle")
    assert record["success"], record
    assert record["hold_time_s"] >= 2.0 and record["drive_distance_m"] >= 0.5
    assert record["knocked_off"] == []
    assert record["object_pose_error_m"] < 1e-9  # exact oracle
    assert set(record["phase_durations_s"]) >= {"transport", "align", "grasp", "lift", "drive_away"}
