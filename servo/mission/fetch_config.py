"""The fetch mission's phases, failure reasons, configuration and status."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from servo.control.coarse import TransportGains
from servo.control.ibvs import IbvsGains
from servo.control.law import Convergence
from servo.control.pbvs import PbvsGains
from servo.errors import ConfigError
from servo.interfaces import Detection, Track2D

SERVO_LAWS = ("pbvs", "ibvs")  # alignment laws: [004 §5.4.1] and [004 §5.4.2]


class Phase(enum.Enum):
    RECOGNISE = "recognise"
    TRANSPORT = "transport"
    INIT_POSE = "init_pose"
    ALIGN = "align"
    GRASP = "grasp"
    LIFT = "lift"
    DRIVE_AWAY = "drive_away"
    # the hand-over's (servo.mission.handover), after DRIVE_AWAY
    FIND_PERSON = "find_person"  # the human tracker on the room cameras
    APPROACH_PERSON = "approach_person"  # the base to a stand-off in front of them
    OFFER = "offer"  # the held object servoed in front of the moving palm, until pulled
    RETREAT = "retreat"  # hand opened: arm back, base away
    DONE = "done"
    FAILED = "failed"


class FailureReason(enum.Enum):
    NOT_FOUND = "not_found"  # the target was never recognised
    LOST_TRACK = "lost_track"  # lost during transport and not re-detected in time
    POSE_INIT_FAILED = "pose_init_failed"
    NO_FEASIBLE_GRASP = "no_feasible_grasp"
    TRACK_LOST_IN_ALIGN = "track_lost_in_align"
    GRASP_MISSED = "grasp_missed"  # the fingers closed on nothing
    DROPPED = "dropped"  # the object left the hand while lifting or driving
    TIMEOUT = "timeout"  # a phase exceeded its time budget
    PERSON_NOT_FOUND = "person_not_found"  # the human tracker never reported the person
    PERSON_LOST = "person_lost"  # the person's track lost for too long
    NOT_TAKEN = "not_taken"  # offered, but no pull felt in time


@dataclass(frozen=True)
class FetchConfig:
    """Mission parameters.

    Attributes:
        timeouts: time budget of each phase [s of mission time]; a phase that
            exceeds it fails the mission (FailureReason.NOT_FOUND in RECOGNISE,
            LOST_TRACK in TRANSPORT while the target is lost, else TIMEOUT).
        transport: gains of the coarse servo that drives the base to the target.
        servo: the alignment law, one of SERVO_LAWS: ``pbvs`` [004 §5.4.1] or
            ``ibvs`` [004 §5.4.2] (on the model's outline points).
        pbvs, ibvs: gains and velocity limits of the two laws.
        align_convergence: pose error at the pre-grasp that ends ALIGN [m, rad].
        approach_convergence: pose error at the grasp that starts closing [m, rad].
        lift_height: how far the grasped object is lifted [m].
        drive_away_distance: base travel that ends DRIVE_AWAY [m];
            drive_away_speed: its backward speed [m/s].
        search_turn_rate: base turn rate while searching for the target [rad/s].
        search_hold_s: after a lost 2-D track in transport, how long the base stands
            still while the detector searches the whole image [s].
        search_detect_period_s: how often the detector runs while searching [s].
        search_backoff_m, search_backoff_speed: a track lost nearer than the
            stand-off plus search_backoff_m backs the base off that far at that speed
            [m, m/s] before it turns towards the side the object was last seen on.
        grip_force: gripping force [N].
        missed_opening: fingers closer than this hold nothing [m].
        max_reinitialisations: how often a model track lost in ALIGN may send the
            mission back to INIT_POSE before it fails.
        reinit_after_lost_s: a model track lost this long in ALIGN is initialised
            again [s].
        unconfirmed_reinit_s: a model track that has not been OK since its start
            (the initial pose unconfirmed by the image's edges) holds the arm still and
            is initialised again after this long lost [s], the camera first backed off
            along its optical axis by ``look_again_backoff_m`` at
            ``look_again_speed`` [m, m/s] to see the object anew.
        tighten_window_grow: where the detector finds nothing close up, the window
            the pose is initialised from is tightened onto the whole object by colour
            segmentation (servo.recognition.segmentation), searching this many times
            the window's size around it (>= 1); None: not tightened.
    """

    timeouts: dict = field(
        default_factory=lambda: {
            Phase.RECOGNISE: 25.0,
            Phase.TRANSPORT: 45.0,
            Phase.INIT_POSE: 4.0,
            Phase.ALIGN: 25.0,
            Phase.GRASP: 12.0,
            Phase.LIFT: 8.0,
            Phase.DRIVE_AWAY: 10.0,
        }
    )
    transport: TransportGains = TransportGains()
    servo: str = "pbvs"
    pbvs: PbvsGains = PbvsGains()
    ibvs: IbvsGains = IbvsGains()
    align_convergence: Convergence = Convergence(2e-3, math.radians(1.0))
    approach_convergence: Convergence = Convergence(1.5e-3, math.radians(1.0))
    lift_height: float = 0.15
    drive_away_distance: float = 0.6
    drive_away_speed: float = 0.2
    search_turn_rate: float = 0.35
    search_hold_s: float = 1.0
    search_detect_period_s: float = 0.2
    search_backoff_m: float = 0.3
    search_backoff_speed: float = 0.1
    grip_force: float = 40.0
    missed_opening: float = 0.005
    max_reinitialisations: int = 3
    reinit_after_lost_s: float = 1.5
    unconfirmed_reinit_s: float = 0.3
    look_again_backoff_m: float = 0.06
    look_again_speed: float = 0.12
    tighten_window_grow: float | None = 3.0

    def __post_init__(self) -> None:
        if not (self.search_hold_s >= 0 and self.search_detect_period_s >= 0):
            raise ConfigError(
                f"FetchConfig.search_hold_s and search_detect_period_s must be >= 0 [s], got "
                f"{self.search_hold_s}, {self.search_detect_period_s}"
            )
        if not (self.search_backoff_m >= 0 and self.search_backoff_speed > 0):
            raise ConfigError(
                f"FetchConfig.search_backoff_m must be >= 0 [m] and search_backoff_speed > 0 "
                f"[m/s], got {self.search_backoff_m}, {self.search_backoff_speed}"
            )
        if not (
            self.unconfirmed_reinit_s >= 0
            and self.look_again_backoff_m >= 0
            and self.look_again_speed > 0
        ):
            raise ConfigError(
                "FetchConfig: need unconfirmed_reinit_s >= 0 [s], look_again_backoff_m >= 0 "
                f"[m] and look_again_speed > 0 [m/s], got {self.unconfirmed_reinit_s}, "
                f"{self.look_again_backoff_m}, {self.look_again_speed}"
            )
        if self.tighten_window_grow is not None and not self.tighten_window_grow >= 1.0:
            raise ConfigError(
                f"FetchConfig.tighten_window_grow must be >= 1 or None, got "
                f"{self.tighten_window_grow}"
            )
        if self.servo not in SERVO_LAWS:
            raise ConfigError(
                f"FetchConfig.servo '{self.servo}' unknown; laws: {', '.join(SERVO_LAWS)}"
            )


@dataclass
class FetchStatus:
    """Where the mission stands: phase, failure (reason and the phase it happened
    in), time per phase [s], the last detection and 2-D track, the pose estimate
    T_cam_obj (4, 4), the last alignment error (6,) [m, rad] and the chosen grasp."""

    phase: Phase
    failure: FailureReason | None
    failure_phase: Phase | None
    phase_durations: dict[str, float]
    detection: Detection | None
    track: Track2D | None
    T_cam_obj: np.ndarray | None
    pose_error: np.ndarray | None  # last PBVS error (6,)
    grasp: str | None
