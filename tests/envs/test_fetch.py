"""The fetch mission end to end with oracle perception: the CI regression."""

import pytest

from envs.episode import run_episode
from envs.tasks.fetch import FetchTaskConfig, fetch_scene
from servo.errors import ConfigError
from servo.perception import parse_perception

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
    with pytest.raises(ConfigError, match="at most one bare"):
        parse_perception("oracle,vision")


def test_every_module_in_vision_builds():
    """``--perception vision`` names the fetch's four modules, each of which has a vision
    implementation; the hand-over's spec adds the slip monitor, vision unless named."""
    from envs.perception_sources import build_perception
    from servo.perception import HANDOVER_MODULES, MODULES, PROTOCOLS

    spec = parse_perception("vision")
    assert spec == dict.fromkeys(("detector", "tracker", "pose_init", "model_tracker"), "vision")
    handover = parse_perception("oracle", HANDOVER_MODULES)
    assert handover["slip_monitor"] == "vision" and handover["model_tracker"] == "oracle"
    assert parse_perception("oracle,slip_monitor=oracle", HANDOVER_MODULES)["slip_monitor"] == (
        "oracle"
    )
    # vision modules need no simulator
    helpers = ("window_refiner", "slip_monitor")
    modules = build_perception(
        None, {**spec, **dict.fromkeys(helpers, "vision")}, 0, "rice_package"
    )
    assert modules.modules == (*MODULES, *helpers)
    for module in (*MODULES, *helpers):
        protocol = PROTOCOLS[module]
        assert isinstance(getattr(modules, module), protocol)
        assert type(getattr(modules, module)).__module__.startswith("servo.")
    with pytest.raises(ConfigError, match="unknown perception module 'slip'"):
        parse_perception("slip=vision")


@pytest.fixture(scope="module")
def records():
    """Seeded episodes, run once per test session."""
    cache = {}

    def get(seed):
        if seed not in cache:
            cache[seed] = run_episode(FetchTaskConfig(), seed, "oracle")
        return cache[seed]

    return get


@pytest.mark.parametrize("seed", [100, 101, 102])
def test_seeded_fetch_episodes_succeed(records, seed):
    record = records(seed)
    assert record["success"], record
    assert record["hold_time_s"] >= 2.0 and record["drive_distance_m"] >= 0.5
    assert record["knocked_off"] == []
    assert record["object_pose_error_m"] < 1e-9  # exact oracle
    assert set(record["phase_durations_s"]) >= {"transport", "align", "grasp", "lift", "drive_away"}


def test_demo_replays_the_episode_eval_ran(records, tmp_path, capsys):
    import json

    import cv2

    from envs.cli import main

    video = tmp_path / "demo.mp4"
    assert main(["demo", "--seed", "100", "--perception", "oracle", "--out", str(video)]) == 0
    shown = json.loads(capsys.readouterr().out)
    evaluated = records(100)
    for key in ("success", "phase_durations_s", "sim_time_s", "hold_time_s", "grasp", "config"):
        assert shown[key] == evaluated[key], key
    cap = cv2.VideoCapture(str(video))
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    mission_time = sum(evaluated["phase_durations_s"].values())
    assert abs(frames - mission_time / 0.04) <= 2  # one frame per control step
    ok, frame = cap.read()
    assert ok and frame.shape[1] > frame.shape[0]  # hand camera | external view


def test_ibvs_alignment_grasps_like_pbvs(records):
    """The image-based law (on the model's points) reaches the same pre-grasp: the
    episode succeeds and its final servo error is as small as with PBVS."""
    ibvs = run_episode(FetchTaskConfig(), 100, "oracle", servo="ibvs")
    assert ibvs["success"], ibvs
    assert ibvs["config"]["servo"] == "ibvs"
    pbvs = records(100)
    assert ibvs["servo_error_m"] < max(2 * pbvs["servo_error_m"], 0.01)
