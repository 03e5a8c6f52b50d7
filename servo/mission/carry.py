"""Carry and place with visual slip monitoring [004 §6.2], [004 Figs. 17–19].

The arm on its pedestal grasps the object it sees with the calibrated
stand-alone camera (eye-to-hand), lifts it, carries it sideways and puts it
down. After the grasp a task monitoring step runs: the model tracker keeps
estimating T_cam_obj, which with the arm's kinematics gives the hand-object
transform T_ee_obj = T_base_ee^-1 T_base_cam T_cam_obj; the slip monitor
compares it with the one at the grasp and the mission reacts to a slip.

    init -> align (PBVS to the pre-grasp on the tracked pose) -> approach
    -> close (then hold still while the monitor takes its reference)
    -> lift -> carry -> place -> release -> retreat -> done

Reactions to a slip (``on_slip``):

* ``stop``: halt and keep holding (terminal phase ``stopped``), for a person
  or a planner to decide;
* ``release``: open the hand (terminal ``handed_over``) — someone is taking
  the object out of the gripper [004 Fig. 17];
* ``tighten``: grip with ``tighten_force_n``, hold still, take a new
  reference on the new hand-object transform and go on; the place pose of
  the hand follows from that new transform, so the object still lands where
  it should.

The mission sees only Observations and the object model; ``servo`` never
imports the simulator.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

import numpy as np

from servo.control.law import Convergence
from servo.control.pbvs import PbvsGains, pbvs_twist
from servo.errors import ConfigError
from servo.geometry.se3 import invert
from servo.grasp.grasps import Grasp, choose_grasp
from servo.grasp.gripper import gripper_occluders
from servo.grasp.slip import VisualSlipMonitor
from servo.interfaces import (
    Command,
    ModelTracker,
    ObjectDetector,
    Observation,
    PoseInitializer,
    SlipMonitor,
    TrackStatus,
    TwistFrame,
)
from servo.mission.common import ModelMission, gripper_settled
from servo.perception import Perception

SLIP_REACTIONS = ("stop", "release", "tighten")


class CarryPhase(enum.Enum):
    INIT = "init"  # detect, initialise the pose, start the model tracker
    ALIGN = "align"  # PBVS to the pre-grasp on the tracked pose
    APPROACH = "approach"  # to the grasp pose, fixed in the base frame
    CLOSE = "close"  # close, settle, hold still for the monitor's reference
    LIFT = "lift"
    CARRY = "carry"
    PLACE = "place"
    RELEASE = "release"
    RETREAT = "retreat"
    DONE = "done"
    STOPPED = "stopped"  # slip -> halted, still holding
    HANDED_OVER = "handed_over"  # slip -> hand opened
    FAILED = "failed"


TERMINAL = (CarryPhase.DONE, CarryPhase.STOPPED, CarryPhase.HANDED_OVER, CarryPhase.FAILED)
MONITORED = (CarryPhase.LIFT, CarryPhase.CARRY, CarryPhase.PLACE)  # a slip -> the reaction
AFTER_SLIP = (CarryPhase.STOPPED, CarryPhase.HANDED_OVER)  # still tracked and reported


@dataclass(frozen=True)
class CarryConfig:
    """Mission parameters.

    Attributes:
        place_offset_m: where to put the object, from where it was grasped,
            in the base frame [m] (x, y, z).
        lift_m: carrying height above the grasp [m].
        place_clearance_m: the object is let go this far above its grasp
            height [m], so it never gets pressed into the table.
        grip_force_n: gripping force [N].
        on_slip: reaction to a slip, one of SLIP_REACTIONS.
        tighten_force_n: gripping force after a slip with ``tighten`` [N].
        hold_frames: frames the hand holds still after closing (and after
            tightening) while the monitor takes its reference.
        mask_gripper: tell the model tracker where the gripper is (its boxes
            placed by the kinematics), so it ignores the object's edges
            behind the fingers instead of locking onto the fingers' own.
        pbvs: gain and velocity limits of every move.
        timeouts: per phase [s of mission time].
    """

    place_offset_m: tuple[float, float, float] = (0.0, 0.15, 0.0)
    lift_m: float = 0.10
    place_clearance_m: float = 0.005
    grip_force_n: float = 15.0
    on_slip: str = "stop"
    tighten_force_n: float = 60.0
    hold_frames: int = 5
    mask_gripper: bool = True
    pbvs: PbvsGains = PbvsGains(gain=1.5, max_linear=0.08, max_angular=0.6)
    align_convergence: Convergence = Convergence(2e-3, math.radians(1.0))
    approach_convergence: Convergence = Convergence(1.5e-3, math.radians(1.0))
    waypoint_tolerance_m: float = 4e-3  # lift and carry waypoints [m]
    missed_opening_m: float = 0.005  # fingers closer than this hold nothing [m]
    timeouts: dict = field(
        default_factory=lambda: {
            CarryPhase.INIT: 2.0,
            CarryPhase.ALIGN: 12.0,
            CarryPhase.APPROACH: 6.0,
            CarryPhase.CLOSE: 4.0,
            CarryPhase.LIFT: 6.0,
            CarryPhase.CARRY: 8.0,
            CarryPhase.PLACE: 6.0,
            CarryPhase.RELEASE: 2.0,
            CarryPhase.RETREAT: 4.0,
        }
    )

    def __post_init__(self) -> None:
        if self.on_slip not in SLIP_REACTIONS:
            raise ConfigError(
                f"CarryConfig.on_slip '{self.on_slip}' unknown; reactions: "
                f"{', '.join(SLIP_REACTIONS)}"
            )
        if not (self.grip_force_n > 0 and self.tighten_force_n > 0):
            raise ConfigError(f"CarryConfig: grip forces must be > 0 N, got {self}")
        if self.lift_m <= 0 or self.place_clearance_m < 0 or self.hold_frames < 1:
            raise ConfigError(
                "CarryConfig: lift_m must be > 0, place_clearance_m >= 0, hold_frames >= 1"
            )


@dataclass
class MonitorSample:
    """One monitored frame.

    Attributes:
        t: time [s].
        T_ee_obj: the estimated hand-object transform (4, 4); None without a track.
        dT_ee_obj: the monitor's filtered change since its reference (4, 4), or None.
        slipping: the monitor's verdict.
    """

    t: float
    T_ee_obj: np.ndarray | None
    dT_ee_obj: np.ndarray | None
    slipping: bool


class CarryMission(ModelMission):
    """Grasp ``target``, carry it and put it down, watching for slip; call step(obs)."""

    def __init__(
        self,
        target: str,
        detector: ObjectDetector,
        pose_initializer: PoseInitializer,
        model_tracker: ModelTracker,
        slip_monitor: SlipMonitor | None = None,
        config: CarryConfig | None = None,
        camera: str = "standalone",
    ) -> None:
        super().__init__(target, camera, CarryPhase.INIT, detector, pose_initializer, model_tracker)
        self.monitor = slip_monitor or VisualSlipMonitor()
        self.config = config or CarryConfig()
        self.failure: str | None = None
        self.grasp: Grasp | None = None
        self.T_base_obj: np.ndarray | None = None  # last tracked estimate
        self.slip_t: float | None = None  # first slip report [s]
        self.slips = 0
        self.samples: list[MonitorSample] = []
        # the hand-object transform at the first grasp (mean position over the hold frames)
        self.T_ee_obj_grasp: np.ndarray | None = None
        self._T_base_obj_grasp: np.ndarray | None = None  # the object where it was grasped
        self._T_ee_obj: np.ndarray | None = None  # the monitor's reference transform
        self._reference: list[np.ndarray] = []
        self._grip_force = self.config.grip_force_n
        self._closing_since: float | None = None
        self._openings: list[float] = []
        self._resume = CarryPhase.LIFT  # where CLOSE goes on after its reference

    @classmethod
    def from_perception(
        cls, target: str, perception: Perception, config: CarryConfig | None = None
    ) -> CarryMission:
        """The mission on ``perception``'s detector, pose initialiser, model tracker and
        slip monitor (the visual one where it has none)."""
        p = perception
        return cls(target, p.detector, p.pose_init, p.model_tracker, p.slip_monitor, config)

    @property
    def finished(self) -> bool:
        """In a terminal phase (after a slip the object is still tracked: keep stepping)."""
        return self.phase in TERMINAL

    def _fail(self, reason: str) -> Command:
        self.failure = reason
        self._enter(CarryPhase.FAILED)
        return Command()

    # ------------------------------------------------------------------ step
    def step(self, obs: Observation) -> Command:
        """The command for this control period."""
        self._t = obs.t
        if self.finished and self.phase not in AFTER_SLIP:
            return Command()
        budget = self.config.timeouts.get(self.phase)
        if budget is not None and self._t - self._phase_start > budget:
            return self._fail(f"timeout_{self.phase.value}")
        frame = obs.frames[self.camera]
        if self.config.mask_gripper:
            T_cam_ee = invert(frame.T_base_cam) @ obs.T_base_ee
            frame = replace(frame, occluders=gripper_occluders(T_cam_ee, obs.gripper_opening))
        if self.phase is CarryPhase.INIT:
            return self._init(obs, frame)
        track = self.model_tracker.update(frame)
        if track.status is not TrackStatus.LOST:
            self.T_base_obj = frame.T_base_cam @ track.T_cam_obj
        T_ee_obj = (
            None if track.status is TrackStatus.LOST else invert(obs.T_base_ee) @ (self.T_base_obj)
        )
        if self.phase in MONITORED:
            reaction = self._monitor(T_ee_obj)
            if reaction is not None:
                return reaction
        elif (
            self.phase in AFTER_SLIP
        ):  # the object is watched on [004 Fig. 19]; the hand keeps still
            self._monitor(T_ee_obj, react=False)
            return self._hold(1.0 if self.phase is CarryPhase.STOPPED else 0.0)
        handler = {
            CarryPhase.ALIGN: self._align,
            CarryPhase.APPROACH: self._approach,
            CarryPhase.CLOSE: self._close,
            CarryPhase.LIFT: self._lift,
            CarryPhase.CARRY: self._carry,
            CarryPhase.PLACE: self._place,
            CarryPhase.RELEASE: self._release,
            CarryPhase.RETREAT: self._retreat,
        }[self.phase]
        return handler(obs, T_ee_obj)

    def _move(self, obs: Observation, T_base_ee_goal: np.ndarray, closure: float | None = 1.0):
        twist, e = pbvs_twist(obs.T_base_ee, T_base_ee_goal, self.config.pbvs)
        command = Command(
            arm_twist=twist,
            arm_frame=TwistFrame.EE,
            gripper_closure=closure,
            grip_force=self._grip_force,
        )
        return command, e

    def _hold(self, closure: float | None = 1.0) -> Command:
        return Command(gripper_closure=closure, grip_force=self._grip_force)

    # ------------------------------------------------------------ monitoring
    def _monitor(self, T_ee_obj: np.ndarray | None, react: bool = True) -> Command | None:
        if T_ee_obj is None:  # no estimate this frame: nothing to compare
            self.samples.append(MonitorSample(self._t, None, None, False))
            return None
        state = self.monitor.update(T_ee_obj)
        self.samples.append(MonitorSample(self._t, T_ee_obj, state.dT_hand_obj, state.slipping))
        if not (state.slipping and react):
            return None
        self.slips += 1
        if self.slip_t is None:
            self.slip_t = self._t
        if self.config.on_slip == "stop":
            self._enter(CarryPhase.STOPPED)
            return self._hold()
        if self.config.on_slip == "release":
            self._enter(CarryPhase.HANDED_OVER)
            return Command(gripper_closure=0.0, grip_force=self._grip_force)
        # tighten: grip harder, hold still and take a new reference
        self._grip_force = self.config.tighten_force_n
        self._resume = self.phase
        self._reference = []
        self._enter(CarryPhase.CLOSE)
        self._closing_since = -math.inf  # closed already: straight to the reference
        return self._hold()

    # ---------------------------------------------------------------- phases
    def _init(self, obs: Observation, frame) -> Command:
        detection = self.detector.detect(frame, self.target)
        if detection is None:
            return self._hold(0.0)
        T_cam_obj = self._start_model_track(frame, detection)
        if T_cam_obj is None:
            return self._hold(0.0)
        self.T_base_obj = frame.T_base_cam @ T_cam_obj
        self.grasp = choose_grasp(self.grasps, self.T_base_obj, obs.T_base_ee)
        if self.grasp is None:
            return self._fail("no_feasible_grasp")
        self._enter(CarryPhase.ALIGN)
        return self._hold(0.0)

    def _align(self, obs: Observation, T_ee_obj) -> Command:
        command, e = self._move(obs, self.T_base_obj @ self.grasp.T_obj_pregrasp, closure=0.0)
        if self.config.align_convergence.reached(e):
            # Look, then move: the object rests, and the fingers will hide it.
            self._T_base_obj_grasp = self.T_base_obj.copy()
            self._enter(CarryPhase.APPROACH)
        return command

    def _approach(self, obs: Observation, T_ee_obj) -> Command:
        command, e = self._move(obs, self._T_base_obj_grasp @ self.grasp.T_obj_ee, closure=0.0)
        if self.config.approach_convergence.reached(e):
            self._closing_since = self._t
            self._openings = []
            self._resume = CarryPhase.LIFT
            self._enter(CarryPhase.CLOSE)
        return command

    def _close(self, obs: Observation, T_ee_obj) -> Command:
        self._openings.append(obs.gripper_opening)
        settled = self._closing_since == -math.inf or gripper_settled(
            self._t, self._closing_since, self._openings
        )
        if not settled:
            return self._hold()
        if obs.gripper_opening < self.config.missed_opening_m:
            return self._fail("grasp_missed")
        if T_ee_obj is not None:
            self._reference.append(T_ee_obj)
        if len(self._reference) >= self.config.hold_frames:
            self._T_ee_obj = self._reference[0]
            if self.T_ee_obj_grasp is None:  # the first grasp's, for reports
                self.T_ee_obj_grasp = self._reference[0].copy()
                self.T_ee_obj_grasp[:3, 3] = np.mean([T[:3, 3] for T in self._reference], axis=0)
            self.monitor.start(self._reference[0])
            for T in self._reference[1:]:
                self.monitor.update(T)
            self._enter(self._resume)
        return self._hold()

    def _place_pose(self) -> np.ndarray:
        """The hand's pose that puts the object at its place (base frame)."""
        T_obj = self._T_base_obj_grasp.copy()
        T_obj[:3, 3] += np.asarray(self.config.place_offset_m)
        T_obj[2, 3] += self.config.place_clearance_m
        return T_obj @ invert(self._T_ee_obj)

    def _waypoint(
        self, obs: Observation, goal: np.ndarray, then: CarryPhase, closure: float | None = 1.0
    ) -> Command:
        """Move the hand to ``goal`` (4, 4); within waypoint_tolerance_m of it, enter ``then``."""
        command, e = self._move(obs, goal, closure)
        if np.linalg.norm(e[:3]) < self.config.waypoint_tolerance_m:
            self._enter(then)
        return command

    def _lift(self, obs: Observation, T_ee_obj) -> Command:
        goal = self._T_base_obj_grasp @ invert(self._T_ee_obj)
        goal[2, 3] += self.config.lift_m
        return self._waypoint(obs, goal, CarryPhase.CARRY)

    def _carry(self, obs: Observation, T_ee_obj) -> Command:
        goal = self._place_pose()
        goal[2, 3] += self.config.lift_m
        return self._waypoint(obs, goal, CarryPhase.PLACE)

    def _place(self, obs: Observation, T_ee_obj) -> Command:
        command, e = self._move(obs, self._place_pose())
        if self.config.approach_convergence.reached(e):
            self._enter(CarryPhase.RELEASE)
        return command

    def _release(self, obs: Observation, T_ee_obj) -> Command:
        if obs.gripper_opening > self.grasp.width + 0.02:
            self._enter(CarryPhase.RETREAT)
        return self._hold(0.0)

    def _retreat(self, obs: Observation, T_ee_obj) -> Command:
        goal = self._place_pose()
        goal[:3, 3] -= self.grasp.pregrasp_distance * goal[:3, 2]
        return self._waypoint(obs, goal, CarryPhase.DONE, closure=0.0)
