"""[002]'s constrained tracker in the living room: found, started and kept from the room
cameras' depth, the robot boxed out, LOST when the person is gone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from envs.capture import humanoid_body_model
from envs.person import PERSON_JOINTS, ROOM_CAMERAS, humanoid_model
from envs.sim import Simulation
from envs.tasks.handover import HandoverTask, handover_scene
from servo.errors import ConfigError
from servo.geometry.boxes import OrientedBox
from servo.geometry.se3 import transform
from servo.human.common.depth import DepthBackground
from servo.human.constrained.room_points import inside_boxes
from servo.human.constrained.room_tracker import ROOM_JOINTS, RoomBodyTracker
from servo.interfaces import Command, TrackStatus

CAMERAS = tuple(ROOM_CAMERAS)


@pytest.fixture(scope="module")
def room():
    scene, _ = handover_scene(HandoverTask(), 3)
    sim = Simulation(scene, observe_cameras=CAMERAS)
    sim.reset(3)
    sim.enable_depth(CAMERAS, seed=3)
    backgrounds = {n: DepthBackground(sim.room_depth.empty_room(n)) for n in CAMERAS}
    km = humanoid_model()
    yield sim, backgrounds, humanoid_body_model(km), km.qpos0
    sim.close()


def test_a_point_on_a_box_is_inside_it_and_one_beside_it_is_not():
    box = OrientedBox(transform(np.eye(3), np.array([1.0, 0.0, 0.0])), np.array([0.1, 0.2, 0.3]))
    P = np.array([[1.05, 0.1, -0.25], [1.15, 0.0, 0.0], [1.12, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert inside_boxes(P, (box,), 0.0).tolist() == [True, False, False, False]
    assert inside_boxes(P, (box,), 0.03).tolist() == [True, False, True, False]


def test_the_room_tracker_finds_the_person_and_follows_the_arms(room):
    sim, backgrounds, model, q_rest = room
    tracker = RoomBodyTracker(model, q_rest, backgrounds, seed=3)
    obs = sim.observe()
    errors = {n: [] for n in ("rhumerus", "lhumerus", "rradius", "rwrist", "root", "rpalm")}
    statuses = []
    while sim.time < 1.2:
        pose = tracker.update(obs.frames)
        statuses.append(pose.status)
        if pose.status is TrackStatus.OK:
            truth = dict(zip(PERSON_JOINTS, sim.person.joint_positions(), strict=True))
            for n, e in errors.items():
                e.append(float(np.linalg.norm(pose.positions_of([n])[0] - truth[n])))
        sim.person.update(sim.time)
        obs = sim.step(Command())
    assert statuses[0] is TrackStatus.OK  # found and started from the first frames' depth
    assert statuses.count(TrackStatus.OK) >= 0.9 * len(statuses)
    assert set(ROOM_JOINTS) <= set(pose.joint_names)
    for name, e in errors.items():  # the robot stands in two of the views
        assert np.median(e) < 0.05, (name, np.median(e))


def test_the_room_tracker_is_lost_without_the_person_and_needs_depth(room):
    sim, backgrounds, model, q_rest = room
    tracker = RoomBodyTracker(model, q_rest, backgrounds, seed=3)
    frames = sim.observe().frames
    assert tracker.update(frames).status is TrackStatus.OK
    # the empty room's depth: nobody there, LOST at once, and again until someone is
    empty = {n: _with_depth(f, sim.room_depth.empty_room(n, 1)[0]) for n, f in frames.items()}
    for _ in range(3):
        pose = tracker.update(empty)
        assert pose.status is TrackStatus.LOST and len(pose.joint_names) == 0
    with pytest.raises(ConfigError, match="depth"):
        tracker.update({n: _with_depth(f, None) for n, f in frames.items()})


def _with_depth(frame, depth):
    return replace(frame, depth=depth)


def test_an_arm_thrown_off_its_points_is_found_again(room):
    """The ICP alone never brings back an arm swung far off (its points are beyond the gate):
    the arm search does, within its period."""
    sim, backgrounds, model, q_rest = room
    tracker = RoomBodyTracker(model, q_rest, backgrounds, seed=3)
    frames = sim.observe().frames
    tracker.update(frames)
    t = tracker.tracker
    names = t.body.limb_names
    S = t.body.landmarks(t.R, t.p)[5]  # the right shoulder
    turn = Rotation.from_rotvec([2.0, 0.0, 0.0]).as_matrix()  # the arm swung 115° up
    for i in (names.index("rupperarm"), names.index("rforearm")):
        t.R[i], t.p[i] = turn @ t.R[i], turn @ (t.p[i] - S) + S
    truth = dict(zip(PERSON_JOINTS, sim.person.joint_positions(), strict=True))
    for _ in range(tracker.config.search_every + 1):  # one search, one ICP after it
        pose = tracker.update(frames)
    assert np.linalg.norm(pose.positions_of(["rwrist"])[0] - truth["rwrist"]) < 0.05


def test_bad_room_tracker_settings_and_no_background_are_refused(room):
    from servo.human.constrained import RoomTrackerConfig

    for bad in ({"search_every": 0}, {"min_explained": 1.5}, {"yaw_hypotheses": 0}):
        with pytest.raises(ConfigError, match="RoomTrackerConfig"):
            RoomTrackerConfig(**bad)
    sim, backgrounds, model, q_rest = room
    with pytest.raises(ConfigError, match="background"):
        RoomBodyTracker(model, q_rest, {})
    tracker = RoomBodyTracker(model, q_rest, {"room0": backgrounds["room0"]})
    with pytest.raises(ConfigError, match="room1"):
        tracker.update(sim.observe().frames)
