"""The hand-over's phases with scripted perception on a kinematic robot (no simulator).

A fake robot integrates the commands exactly (the base's planar twist, the hand's
twist); a fake human tracker reports a person whose palm the test moves; a fake
model tracker reports the held object where the hand holds it, displaced once the
test's person pulls.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, se3_exp
from servo.interfaces import CameraFrame, HumanPose, ModelTrack, Observation, TrackStatus
from servo.mission.fetch import FailureReason, Phase
from servo.mission.handover import (
    BODY_JOINTS,
    HandoverConfig,
    HandoverMission,
    _fingers_across,
)

CAM = CameraModel.from_fovy(1.0, 320, 240)
DT = 0.04
T_EE_CAM = se3_exp(np.array([0.0, -0.07, 0.05, 0.0, 0.0, 0.0]))
TARGET = "rice_package"


def planar(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 3] = x, y
    return T


class FakeRobot:
    """Integrates commands: base twist (vx, vy, wz) in the base frame; hand twist in the
    hand's frame (relative to the base); the hand camera rides on the hand."""

    def __init__(self) -> None:
        self.T_odom_base = np.eye(4)
        self.T_base_ee = np.eye(4)
        self.T_base_ee[:3, :3] = np.diag([1.0, -1.0, -1.0])  # pointing down, as a top grasp
        self.T_base_ee[:3, 3] = (0.55, 0.05, 1.05)
        self.opening = 0.055
        self.t = 0.0

    def obs(self) -> Observation:
        frame = CameraFrame(
            "hand", np.zeros((240, 320, 3), np.uint8), CAM, self.T_base_ee @ T_EE_CAM, self.t
        )
        return Observation(
            self.t,
            {"hand": frame},
            np.zeros(6),
            np.zeros(6),
            self.opening,
            0.0,
            self.T_odom_base.copy(),
            self.T_base_ee.copy(),
        )

    def step(self, command) -> None:
        vx, vy, wz = command.base_twist * DT
        self.T_odom_base = self.T_odom_base @ planar(vx, vy, wz)
        self.T_base_ee = self.T_base_ee @ se3_exp(command.arm_twist * DT)
        if command.gripper_closure is not None and command.gripper_closure < 1.0:
            self.opening = max(self.opening, 0.12 * (1.0 - command.gripper_closure))
        self.t = round(self.t + DT, 6)


class FakePerson:
    """A HumanTracker: the person at ``root`` (room frame), palm given by ``palm(t)``,
    LOST where ``lost(t)``."""

    def __init__(
        self, robot: FakeRobot, palm, lost=lambda t: False, root=(2.0, 0.3), extra=None
    ) -> None:
        self.robot, self.palm, self.lost = robot, palm, lost
        self.root = np.array([*root, 1.0])
        self.extra = extra  # None: every BODY_JOINT on the pelvis's vertical; else name -> (3,)

    def update(self, frames: dict) -> HumanPose:
        t = self.robot.t
        if self.extra is None:
            names = (*BODY_JOINTS, "rpalm")
            P = [self.root + [0.0, 0.0, 0.02 * k - 0.1] for k in range(len(BODY_JOINTS))]
        else:  # an upper-body tracker: the pelvis and what ``extra`` names, no legs
            names = ("root", *self.extra, "rpalm")
            P = [self.root, *self.extra.values()]
        P = np.vstack([*P, self.palm(t)])
        status = TrackStatus.LOST if self.lost(t) else TrackStatus.OK
        return HumanPose(np.zeros(56), P, status, names)


class HeldObject:
    """A ModelTracker: the object where the hand holds it, slid by ``pull_m`` along the
    hand's x once ``pulled(t)``."""

    def __init__(self, robot: FakeRobot, T_ee_obj: np.ndarray, pulled=lambda t: False) -> None:
        self.robot, self.T_ee_obj, self.pulled = robot, T_ee_obj, pulled
        self.started = 0

    def start(self, frame, label, T_cam_obj):
        self.started += 1
        return self.update(frame)

    def update(self, frame) -> ModelTrack:
        T = self.T_ee_obj.copy()
        if self.pulled(self.robot.t):
            T[0, 3] += 0.03
        T_cam_obj = invert(T_EE_CAM) @ T
        return ModelTrack(T_cam_obj, np.eye(6) * 1e-6, TrackStatus.OK)


class RefusesThePull(HeldObject):
    """A tracker whose motion model refuses a sliding object: once the pull starts, every
    update after a start() reports LOST (at the measured, slid pose); a start() there
    reports it OK."""

    def __init__(self, robot, T_ee_obj, pulled) -> None:
        super().__init__(robot, T_ee_obj, pulled)
        self.fresh = False  # the last call was a start()

    def start(self, frame, label, T_cam_obj):
        self.started += 1
        self.fresh = True
        return HeldObject.update(self, frame)

    def update(self, frame) -> ModelTrack:
        track = HeldObject.update(self, frame)
        sliding, self.fresh = self.pulled(self.robot.t) and not self.fresh, False
        return replace(track, status=TrackStatus.LOST) if sliding else track


def make(palm, lost=lambda t: False, pulled=lambda t: False, config=None):
    robot = FakeRobot()
    mission = HandoverMission(
        TARGET, None, None, None, None, None, (), np.eye(4), config=config or HandoverConfig()
    )
    grasp = mission.grasps[0]
    mission.model_tracker = HeldObject(robot, invert(grasp.T_obj_ee), pulled)
    mission.human_tracker = FakePerson(robot, palm, lost)
    mission.begin_handover(grasp, 0.0)
    return robot, mission


def run(robot, mission, seconds: float, watch=None):
    phases = [mission.phase]
    while robot.t < seconds and not mission.finished:
        command = mission.step(robot.obs())
        if watch is not None:
            watch(robot, mission)
        robot.step(command)
        if mission.phase is not phases[-1]:
            phases.append(mission.phase)
    return phases


def palm_ahead(t):
    """A palm held out 0.45 m in front of the pelvis (towards the robot), swaying."""
    return np.array([1.55 + 0.02 * math.sin(2 * math.pi * t / 3), 0.15, 1.12])


def held_in_odom(robot, mission):
    T = robot.T_odom_base @ robot.T_base_ee @ mission._T_ee_obj
    return T[:3, 3]


def test_person_found_approached_offered_and_released_on_the_pull():
    pull_at = {"t": None}

    def watch(robot, mission):  # the person pulls 1 s after the object came near the palm
        near = np.linalg.norm(held_in_odom(robot, mission) - palm_ahead(robot.t)) < 0.2
        if near and pull_at["t"] is None:
            pull_at["t"] = robot.t + 1.0

    def pulled(t):
        return pull_at["t"] is not None and t > pull_at["t"]

    robot, mission = make(palm_ahead, pulled=pulled)
    clearances = []

    def watch_all(robot, mission):
        watch(robot, mission)
        base = robot.T_odom_base[:2, 3]
        clearances.append(np.linalg.norm(base - [2.0, 0.3]))

    phases = run(robot, mission, 60.0, watch_all)
    assert phases == [
        Phase.FIND_PERSON,
        Phase.APPROACH_PERSON,
        Phase.OFFER,
        Phase.RETREAT,
        Phase.DONE,
    ]
    h = mission.handover
    assert min(clearances) >= h.base_radius_m + h.min_clearance_m + h.body_radius_m - 0.01
    assert mission.released_at > pull_at["t"]  # released on the pull, not before
    assert mission.released_at - pull_at["t"] < 0.5  # ... and soon after it
    # the fingers opened just clear of the object, not wide (into the person's wrist)
    clearance = robot.opening - mission.grasp.width
    assert mission.handover.release_clearance_m <= clearance < 0.03


def test_a_held_track_lost_on_the_pull_starts_again_and_the_pull_is_seen():
    pull_at = {"t": None}

    def pulled(t):
        return pull_at["t"] is not None and t > pull_at["t"]

    robot, mission = make(palm_ahead)
    mission.model_tracker = tracker = RefusesThePull(robot, mission._T_ee_obj, pulled)

    def watch(robot, mission):
        if mission.offered_at is not None and pull_at["t"] is None:
            pull_at["t"] = robot.t + 1.0

    phases = run(robot, mission, 60.0, watch)
    assert Phase.RETREAT in phases and mission.released_at > pull_at["t"]
    assert mission.released_at - pull_at["t"] < 0.5
    assert tracker.started >= 3  # the offer's start, then one per refused frame


class LostFarOff(HeldObject):
    """A tracker that, once watching, reports LOST with a pose 10 cm off (the hand in
    front of the object, say) every other frame, until the pull."""

    def __init__(self, robot, T_ee_obj, pulled) -> None:
        super().__init__(robot, T_ee_obj, pulled)
        self.calls = 0

    def update(self, frame) -> ModelTrack:
        track = HeldObject.update(self, frame)
        self.calls += 1
        if self.calls % 2 or self.pulled(self.robot.t):
            return track
        T = track.T_cam_obj.copy()
        T[:3, 3] += [0.1, 0.0, 0.0]
        return ModelTrack(T, track.covariance, TrackStatus.LOST)


def test_a_lost_track_far_from_the_held_object_is_not_taken_for_a_pull():
    pull_at = {"t": None}

    def pulled(t):
        return pull_at["t"] is not None and t > pull_at["t"]

    robot, mission = make(palm_ahead)
    mission.model_tracker = LostFarOff(robot, mission._T_ee_obj, pulled)

    def watch(robot, mission):
        if mission.offered_at is not None and pull_at["t"] is None:
            pull_at["t"] = robot.t + 3.0

    run(robot, mission, 60.0, watch)
    assert mission.released_at is not None and mission.released_at > pull_at["t"]


def test_the_object_is_held_out_in_front_of_the_palm_then_held_still_for_the_hand():
    held, offsets = [], []

    def watch(robot, mission):
        if mission.phase is Phase.OFFER and mission._offer_point is not None:
            held.append(held_in_odom(robot, mission))
            offsets.append(held[-1] - palm_ahead(robot.t))

    robot, mission = make(palm_ahead)
    run(robot, mission, 30.0, watch)
    assert len(held) > 100, "the object never reached its offer point"
    h = mission.handover
    first = np.linalg.norm(offsets[0][:2])
    # 8 cm in front of the palm, towards the robot (the palm sways 2 cm)
    assert first == pytest.approx(h.offer_distance_m, abs=0.03)
    assert offsets[0][0] < 0
    assert np.ptp(np.array(held), axis=0).max() < 0.01  # then still while the hand sways


def test_the_base_keeps_clear_of_a_foot_an_upper_body_tracker_reports():
    """A tracker without legs (the room's vision tracker) reports the pelvis, the thorax
    and one foot stepped 0.3 m towards the robot: the base keeps its clearance from the
    foot, and joints it does not report are not asked for."""
    foot = np.array([1.7, 0.3, 0.1])
    robot, mission = make(palm_ahead)
    mission.human_tracker = FakePerson(
        robot, palm_ahead, extra={"thorax": np.array([2.0, 0.3, 1.3]), "rfoot": foot}
    )
    to_foot = []

    def watch(robot, mission):
        to_foot.append(np.linalg.norm(robot.T_odom_base[:2, 3] - foot[:2]))

    phases = run(robot, mission, 25.0, watch)
    assert Phase.OFFER in phases
    h = mission.handover
    assert min(to_foot) >= h.base_radius_m + h.min_clearance_m + h.body_radius_m - 0.01


def test_a_person_who_never_pulls_fails_as_not_taken():
    robot, mission = make(palm_ahead)
    run(robot, mission, 80.0)
    assert mission.failure is FailureReason.NOT_TAKEN
    assert mission.failure_phase is Phase.OFFER
    assert mission.released_at is None


def test_a_person_never_seen_fails_as_not_found():
    robot, mission = make(palm_ahead, lost=lambda t: True)
    run(robot, mission, 30.0)
    assert mission.failure is FailureReason.PERSON_NOT_FOUND
    assert robot.t == pytest.approx(mission.handover.timeouts[Phase.FIND_PERSON], abs=0.1)


def test_a_track_lost_while_approaching_holds_still_then_fails_as_person_lost():
    moved_while_lost = []

    def watch(robot, mission):
        if 2.0 < robot.t < 2.0 + mission.handover.person_lost_s:
            moved_while_lost.append(robot.T_odom_base[:2, 3].copy())

    robot, mission = make(palm_ahead, lost=lambda t: t > 2.0)
    run(robot, mission, 30.0, watch)
    assert mission.failure is FailureReason.PERSON_LOST
    assert mission.failure_phase is Phase.APPROACH_PERSON
    assert np.ptp(np.array(moved_while_lost), axis=0).max() < 0.02  # the base held still


def test_a_hand_that_moves_away_is_followed_to_its_new_place():
    def palm(t):  # held out, then moved 0.3 m to the person's side at 20 s
        return palm_ahead(t) + (np.array([0.0, 0.3, 0.0]) if t > 20.0 else 0.0)

    robot, mission = make(palm)
    run(robot, mission, 30.0)
    final = held_in_odom(robot, mission) - palm(robot.t)
    assert np.linalg.norm(final[:2]) == pytest.approx(mission.handover.offer_distance_m, abs=0.04)


def test_the_fingers_are_turned_to_close_across_the_persons_approach():
    R = np.diag([1.0, -1.0, -1.0]) @ np.array(
        [[math.cos(0.4), -math.sin(0.4), 0], [math.sin(0.4), math.cos(0.4), 0], [0, 0, 1]]
    )
    for u in (np.array([1.0, 0, 0]), np.array([0.6, 0.8, 0.0])):
        turned = _fingers_across(R, u)
        assert abs(turned[:, 0] @ u) < 1e-9  # the closing axis perpendicular to u
        assert np.allclose(turned[:, 2], R[:, 2])  # the approach axis kept


def test_the_room_frames_carry_the_held_object_as_a_known_occluder():
    """A tracker looking at the person from the room must not take the object the robot
    holds for the person's hand: the mission boxes it out where its grasp puts it."""
    robot, mission = make(palm_ahead)
    mission.room_cameras = ("room0",)
    T_room_cam = np.eye(4)
    T_room_cam[:3, 3] = (-2.0, 2.5, 2.4)
    obs = robot.obs()
    room = CameraFrame("room0", np.zeros((240, 320, 3), np.uint8), CAM, T_room_cam, robot.t)
    obs.frames["room0"] = room
    frames = mission._room_frames(obs)
    box = frames["room0"].occluders[-1]
    T_room_obj = mission.T_room_odom @ obs.T_odom_base @ obs.T_base_ee @ mission._T_ee_obj
    assert np.allclose(T_room_cam @ box.T_frame_box, T_room_obj)
    assert np.allclose(box.half_size_m, mission.model.half_extents)
    assert room.occluders == ()  # the observation's own frame is left as it was
