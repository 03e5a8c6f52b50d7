"""The carry-and-place mission with slip monitoring, in a kinematic world (no simulator).

The hand integrates the commanded twists exactly; the object rests on the
table or rides in the hand, and a scripted tracker reports its pose without
error. A slip slides the object along the approach axis in the hand.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, so3_exp, transform
from servo.interfaces import CameraFrame, Detection, ModelTrack, Observation, TrackStatus
from servo.mission.carry import CarryConfig, CarryMission, CarryPhase

DT = 0.04
CAM = CameraModel.from_fovy(math.radians(45), 320, 240)
T_BASE_CAM = transform(so3_exp(np.array([-2.2, 0.0, 0.0])), [0.45, -0.5, 0.45])
WIDTH = 0.055  # the rice package across the fingers [m]


class World:
    """Kinematic hand and object; ``slip_speed`` [m/s] along the approach while slipping."""

    def __init__(self, slip_from: float | None = None, slip_speed: float = 0.05) -> None:
        self.T_base_ee = transform(so3_exp(np.array([math.pi, 0.0, 0.0])), [0.45, 0.05, 0.35])
        self.T_base_obj = transform(so3_exp(np.array([0.0, 0.0, -1.4])), [0.5, 0.0, 0.09])
        self.T_ee_obj: np.ndarray | None = None
        self.opening, self.grip_force = 0.11, 15.0
        self.slip_from, self.slip_speed = slip_from, slip_speed
        self.slipped_m = 0.0

    def observe(self, t: float) -> Observation:
        frame = CameraFrame("standalone", np.zeros((240, 320, 3), np.uint8), CAM, T_BASE_CAM, t)
        return Observation(
            t, {"standalone": frame}, np.zeros(6), np.zeros(6), self.opening,
            self.grip_force, np.eye(4), self.T_base_ee.copy(),
        )  # fmt: skip

    def apply(self, command, t: float) -> None:
        if command.grip_force is not None:
            self.grip_force = command.grip_force
        v, w = command.arm_twist[:3], command.arm_twist[3:]
        R = self.T_base_ee[:3, :3]
        self.T_base_ee = transform(R @ so3_exp(w * DT), self.T_base_ee[:3, 3] + R @ v * DT)
        if command.gripper_closure == 1.0 and self.T_ee_obj is None:
            self.T_ee_obj = invert(self.T_base_ee) @ self.T_base_obj
            self.opening = WIDTH
        elif command.gripper_closure == 0.0 and self.T_ee_obj is not None:
            self.T_ee_obj, self.opening = None, 0.11
        if self.T_ee_obj is not None:
            slipping = self.slip_from is not None and t >= self.slip_from and self.grip_force < 50
            if slipping:
                step = self.slip_speed * DT
                self.T_ee_obj = self.T_ee_obj.copy()
                self.T_ee_obj[2, 3] += step  # out of the hand along the approach
                self.slipped_m += step
            self.T_base_obj = self.T_base_ee @ self.T_ee_obj


class Finds:
    def detect(self, frame, label):
        return Detection(label, (140, 100, 30, 60), 2.0)


class Exact:
    """Pose initialiser and model tracker: the world's object pose, exactly."""

    def __init__(self, world: World) -> None:
        self.world = world

    def initialize(self, frame, detection):
        return invert(frame.T_base_cam) @ self.world.T_base_obj

    def start(self, frame, label, T_cam_obj):
        return self.update(frame)

    def update(self, frame):
        T = invert(frame.T_base_cam) @ self.world.T_base_obj
        return ModelTrack(T, np.eye(6) * 1e-6, TrackStatus.OK)


def _run(world: World, config: CarryConfig, t_max: float = 60.0):
    exact = Exact(world)
    mission = CarryMission("rice_package", Finds(), exact, exact, config=config)
    t, phases = 0.0, []
    start = world.T_base_obj.copy()
    while t < t_max and mission.phase not in (CarryPhase.DONE, CarryPhase.FAILED):
        command = mission.step(world.observe(t))
        phases.append(mission.phase)
        world.apply(command, t)
        t += DT
    return mission, start, phases


def test_a_firm_grasp_is_carried_and_placed_where_asked():
    world = World()
    config = CarryConfig()
    mission, start, phases = _run(world, config)
    assert mission.phase is CarryPhase.DONE, mission.failure
    assert mission.slip_t is None
    assert CarryPhase.CARRY in phases and CarryPhase.PLACE in phases
    placed = world.T_base_obj[:3, 3] - start[:3, 3]
    want = np.array(config.place_offset_m) + [0.0, 0.0, config.place_clearance_m]
    assert np.allclose(placed, want, atol=2e-3)
    assert world.T_ee_obj is None  # let go


@pytest.mark.parametrize("reaction", ["stop", "release", "tighten"])
def test_a_slip_is_reported_within_a_few_frames_and_handled(reaction):
    world = World(slip_from=None)
    config = CarryConfig(on_slip=reaction)
    exact = Exact(world)
    mission = CarryMission("rice_package", Finds(), exact, exact, config=config)
    start = world.T_base_obj.copy()
    t, slip_onset, crossed = 0.0, None, None
    after = []
    while t < 60.0 and mission.phase is not CarryPhase.DONE:
        command = mission.step(world.observe(t))
        if mission.slip_t is not None:
            after.append(command)
            if reaction != "tighten" and len(after) > 20:
                break
        if mission.phase is CarryPhase.CARRY and slip_onset is None:
            slip_onset = world.slip_from = t + 0.3
        world.apply(command, t)
        if crossed is None and world.slipped_m > 0.01:
            crossed = t
        t += DT
    assert mission.slip_t is not None and crossed is not None
    # 5 cm/s: 1 cm after 0.2 s; the monitor's 7 mm threshold, median and persistence
    assert mission.slip_t - crossed <= 0.2
    assert mission.slip_t >= slip_onset  # nothing before the slip began
    if reaction == "stop":
        assert mission.phase is CarryPhase.STOPPED
        assert all(not np.any(c.arm_twist) and c.gripper_closure == 1.0 for c in after)
    elif reaction == "release":
        assert mission.phase is CarryPhase.HANDED_OVER
        assert all(c.gripper_closure == 0.0 for c in after)
    else:  # tightened: the slip stops, and the object still lands at its place
        assert mission.phase is CarryPhase.DONE
        assert all(c.grip_force == config.tighten_force_n for c in after)
        assert 0.007 < world.slipped_m < 0.03
        placed = world.T_base_obj[:3, 3] - start[:3, 3]
        want = np.array(config.place_offset_m) + [0.0, 0.0, config.place_clearance_m]
        assert np.allclose(placed, want, atol=2e-3)  # from the new hand-object transform


def test_bad_reaction_is_named():
    with pytest.raises(ConfigError, match="on_slip 'panic' unknown"):
        CarryConfig(on_slip="panic")
