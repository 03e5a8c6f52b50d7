"""The living room's person, the take's script and one hand-over episode."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from envs.person import ARM_LENGTH_M, PERSON_JOINTS, PersonPlacement
from envs.sim import Simulation
from envs.tasks.handover import HandoverTask, PersonScript, Take, handover_scene
from servo.errors import ConfigError
from servo.interfaces import Command

TASK = HandoverTask()


@pytest.fixture(scope="module")
def scene_and_draw():
    return handover_scene(TASK, 3)


def test_the_person_is_placed_by_the_seed_within_the_asked_distance():
    for seed in range(40):
        scene, draw = handover_scene(TASK, seed)
        p = scene.person
        d = math.hypot(p.x - 2.6, p.y)  # from the table's centre
        assert TASK.person_distance[0] <= d <= TASK.person_distance[1]
        assert TASK.palm_height[0] <= draw.palm_height_m <= TASK.palm_height[1]
        assert abs(p.y) >= 1.3  # beside the open floor the robot drives over
    assert handover_scene(TASK, 7) == handover_scene(TASK, 7)
    assert handover_scene(TASK, 7) != handover_scene(TASK, 8)


def test_bad_person_settings_are_refused_by_name():
    with pytest.raises(ConfigError, match="palm_height"):
        HandoverTask(palm_height=(0.2, 1.0))
    with pytest.raises(ConfigError, match="sway_m"):
        PersonPlacement(1.0, 1.5, 0.0, sway_m=0.5)
    with pytest.raises(ConfigError, match="PersonPlacement"):
        PersonPlacement(float("nan"), 1.5, 0.0)


def _reach(scene, draw, seconds=2.5):
    sim = Simulation(scene, observe_cameras=())
    sim.reset(3)
    script = PersonScript(sim, TASK, draw)
    script._start_reach(sim.time)
    for _ in range(int(seconds / scene.control_period)):
        script.control()
        sim.step(Command())
    return sim, script


def test_the_reach_puts_the_palm_at_its_goal_swaying_and_is_deterministic(scene_and_draw):
    scene, draw = scene_and_draw
    sim, script = _reach(scene, draw)
    person = sim.person
    assert person.reach_blend == 1.0
    palm, goal = person.palm(), person.reach_goal
    # the goal within the arm's reach; the palm on it but for the body's sway
    assert np.linalg.norm(goal - person.shoulder()) <= ARM_LENGTH_M
    assert np.linalg.norm(palm - goal) <= scene.person.sway_m * 1.2 + 0.01
    assert abs(palm[2] - goal[2]) < 0.01  # the sway is horizontal
    again, _ = _reach(scene, draw)
    assert np.array_equal(again.data.mocap_pos, sim.data.mocap_pos)
    joints = person.joint_positions()
    assert joints.shape == (len(PERSON_JOINTS), 3)
    assert np.allclose(joints[PERSON_JOINTS.index("rpalm")], palm)
    sim.close()
    again.close()


def test_the_person_is_a_body_the_robot_collides_with(scene_and_draw):
    scene, _ = scene_and_draw
    p = scene.person
    start = (p.x - 0.9 * math.cos(p.yaw), p.y - 0.9 * math.sin(p.yaw), p.yaw)
    sim = Simulation(replace(scene, robot_start=start), observe_cameras=())
    sim.reset(3)
    assert sim.robot_person_contacts() == []  # standing on the floor touches nothing
    towards = np.array([0.3, 0.0, 0.0])  # the base faces the person: drive at them
    hits = []
    for _ in range(100):
        sim.step(Command(base_twist=towards))
        hits += sim.robot_person_contacts()
    assert hits, "the base drove through the person"
    assert all(b.startswith("person_") and not a.startswith("person_") for a, b in hits)
    sim.close()


def test_the_person_grips_an_object_held_near_the_palm_and_pulls_within_strength(
    scene_and_draw,
):
    scene, draw = scene_and_draw
    sim, script = _reach(scene, draw)
    person = sim.person
    T = np.eye(4)
    T[:3, 3] = person.palm() + np.array([0.0, 0.0, 0.12])  # the rice package above the palm
    dwell = int(math.ceil(TASK.take_dwell_s / scene.control_period))
    states = []
    for _ in range(dwell + 3):
        sim.place_prop(TASK.target, T)  # held there (re-placed every step)
        script.control()
        states.append(script.state)
        if script.state is Take.GRIPPING:
            break
        sim.step(Command())
    assert script.gap_m <= TASK.take_gap_m
    # gripped after the dwell, not before
    assert states[-1] is Take.GRIPPING and len(states) - 1 == pytest.approx(dwell, abs=1)
    script(sim)  # one substep's force
    force = sim.data.xfrc_applied[sim.props[TASK.target].body_id, :3]
    assert 0 < np.linalg.norm(force) <= draw.strength_n + 1e-9
    sim.close()


def test_one_oracle_handover_hands_the_object_to_the_person():
    from envs.episode import run_episode

    record = run_episode(TASK, 3, "oracle")
    assert record["success"], record["failure"]
    assert record["taken"] and record["robot_person_contacts"] == 0
    assert record["release_gap_m"] <= TASK.take_gap_m
    assert record["closest_base_to_person_m"] >= 0.45
    assert record["palm_error_median_m"] == 0.0  # the oracle's palm is the true one
    assert "approach_person" in record["phase_durations_s"]


def test_one_handover_with_the_vision_human_tracker_serves_the_tracked_palm():
    """[002]'s tracker on the room's depth finds the person and follows the palm; the
    fetch and the release on oracles (the human tracker alone is under test)."""
    from envs.episode import run_episode

    record = run_episode(TASK, 3, "oracle,human_tracker=vision")
    assert record["success"], record["failure"]
    assert record["robot_person_contacts"] == 0
    assert record["palm_error_median_m"] < 0.04  # the palm served, against the true one
    assert record["human_tracker_ok_wrong"] <= 0.05 * record["human_tracker_ok"]
    assert record["human_tracker_updates"] > 10


def test_the_vision_model_tracker_sees_the_held_object_and_the_pull():
    """The hand camera sees the object it holds (4.5 cm away at the nearest), the edge
    tracker follows it in the hand, and the slip monitor on its estimates opens the hand
    when the person pulls: released at the palm, taken, no contact."""
    from envs.episode import run_episode

    record = run_episode(TASK, 3, "oracle,model_tracker=vision")
    assert record["success"], record["failure"]
    assert record["taken"] and record["robot_person_contacts"] == 0
    assert record["release_gap_m"] <= TASK.take_gap_m
    assert record["model_track_ok_wrong"] <= 0.02 * record["model_track_ok"]


def test_the_handover_perception_takes_a_human_tracker():
    spec = TASK.check_perception("vision,human_tracker=oracle")
    assert spec["human_tracker"] == "oracle" and spec["detector"] == "vision"
    assert TASK.check_perception("oracle,human_tracker=vision")["human_tracker"] == "vision"
    assert TASK.check_perception("vision")["human_tracker"] == "vision"
    for refused in ("oracle,human_tracker=elsewhere", "oracle,human_tracker=my_pkg.mod:make"):
        with pytest.raises(ConfigError, match="human_tracker"):
            TASK.check_perception(refused)  # before any episode, not as failed records


def test_the_room_view_is_the_nearest_camera_with_the_tracked_palm_drawn(scene_and_draw):
    from envs.oracles import OracleHumanTracker
    from envs.person import ROOM_CAMERAS, nearest_room_camera
    from envs.tasks.handover_episode import room_view

    for name, eye in ROOM_CAMERAS.items():
        assert nearest_room_camera(np.array(eye[:2]) * 0.9) == name
    scene, _ = scene_and_draw
    sim = Simulation(scene, observe_cameras=())
    sim.reset(3)
    pose = OracleHumanTracker(sim).update({})
    plain, drawn = room_view(sim, None), room_view(sim, pose)
    red = (drawn[..., 0] > 200) & (drawn[..., 1] < 80) & (drawn[..., 2] < 80)
    assert red.any() and not np.array_equal(plain, drawn)
    name = nearest_room_camera(sim.person.root_xy())
    T = np.linalg.inv(sim.T_world_camera(name))
    palm = T[:3, :3] @ sim.person.palm() + T[:3, 3]
    u, v = sim.camera_model(name).project(palm[None])[0]
    rows, cols = np.nonzero(red)
    assert np.min(np.hypot(cols - u, rows - v)) < 3  # the red dot on the true palm
    sim.close()
