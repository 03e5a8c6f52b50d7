"""The hand-over mission's parameters (servo.mission.handover)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from servo.control.pbvs import PbvsGains
from servo.errors import ConfigError
from servo.mission.fetch_config import FetchConfig, Phase


@dataclass(frozen=True)
class HandoverConfig:
    """The hand-over's parameters (the fetch's are ``fetch``).

    Attributes:
        offer_distance_m: the object's centre this far in front of the palm,
            towards the robot [m].
        offer_height_m: ... and this far above it [m], so that the hand meets the
            object's lower part, away from the fingers that hold its top; but never
            above ``max_offer_height_m`` [m], the top grasp's reach at the stand-off
            (the person's hand then comes down to the object; the object is held out
            farther by half what it is held lower, 8 cm at most, keeping the robot's
            wrist off the hand).
        min_clearance_m: the base's bumper never planned closer than this to the
            person's body [m]: ``body_radius_m`` about the tracked joints of the trunk,
            head and legs (BODY_JOINTS), the bumper ``base_radius_m`` about the base
            centre.
        standoff_m: the base centre's distance from the person's pelvis at the
            stand-off [m] (at least the clearance's: base, clearance and body radii).
        carry_point_m: where the held object's centre is brought while approaching
            (base frame) [m]; the offer then moves it out to the palm.
        palm_out_m: the offer starts once the palm is this far ahead of the pelvis [m].
        base_gain: proportional gain of the base's approach [1/s]; base_max_speed
            [m/s], base_max_turn [rad/s]; arrive_m, arrive_rad: the stand-off's
            tolerance.
        base_creep_gain, base_creep_speed: while offering, the base helps the arm
            towards the palm with this gain [1/s] and speed bound [m/s].
        offer_tolerance_m: the object this close to its offer point is held still
            there for the hand to come [m]; follow_again_m: a palm that moves this far
            from where it was then is followed again [m]; offer_stall_s:
            an arm that came no nearer by 5 mm for this long holds where it is [s].
        ease_grip_within_m: the object this close to the palm [m]: the grip eases to
            ``offer_grip_force_n`` and the slip monitor starts.
        offer_grip_force_n: the grip while offering [N] (a person can draw the
            object out against it).
        restart_within_m: a held object's track lost while the slip monitor watches
            starts again from the tracker's last measurement within this distance of
            where the last two estimates put it in the hand [m], else from there;
            coast_frames: for up to this many frames after an OK one, a lost track's
            pose that near still goes to the slip monitor.
        palm_velocity_time_constant_s: low-pass of the palm's velocity for the
            feed-forward [s].
        person_lost_s: the person's track may be lost this long [s].
        release_clearance_m: the fingers open to the grasp's width and this [m],
            the closure lowered by ``release_step`` a period until they have.
        retreat_arm_m: how far the hand backs off along its approach axis after the
            release [m], once the fingers have opened for ``open_s`` [s] (then the
            base backs away, at the latest ``back_off_s`` [s] later);
            retreat_base_m, retreat_speed: the base's backing away [m, m/s].
        pbvs: the offer's and retreat's arm gains.
        timeouts: per hand-over phase [s].
    """

    fetch: FetchConfig = field(default_factory=FetchConfig)
    offer_distance_m: float = 0.08
    offer_height_m: float = 0.05
    max_offer_height_m: float = 1.15
    min_clearance_m: float = 0.45
    base_radius_m: float = 0.305
    body_radius_m: float = 0.15
    standoff_m: float = 0.95
    carry_point_m: tuple[float, float, float] = (0.32, 0.0, 1.15)
    palm_out_m: float = 0.15
    base_gain: float = 0.8
    base_creep_gain: float = 0.6
    base_creep_speed: float = 0.1
    base_max_speed: float = 0.3
    base_max_turn: float = 0.6
    arrive_m: float = 0.04
    arrive_rad: float = math.radians(4.0)
    offer_tolerance_m: float = 0.02
    follow_again_m: float = 0.15
    offer_stall_s: float = 1.0
    ease_grip_within_m: float = 0.3
    offer_grip_force_n: float = 15.0
    restart_within_m: float = 0.03
    coast_frames: int = 2
    palm_velocity_time_constant_s: float = 0.3
    person_lost_s: float = 3.0
    retreat_arm_m: float = 0.12
    open_s: float = 0.5
    release_clearance_m: float = 0.015
    release_step: float = 0.1
    back_off_s: float = 1.5
    retreat_base_m: float = 0.4
    retreat_speed: float = 0.15
    pbvs: PbvsGains = PbvsGains(gain=2.0, max_linear=0.12, max_angular=0.6)
    timeouts: dict = field(
        default_factory=lambda: {
            Phase.FIND_PERSON: 15.0,
            Phase.APPROACH_PERSON: 40.0,
            Phase.OFFER: 25.0,
            Phase.RETREAT: 10.0,
        }
    )

    def __post_init__(self) -> None:
        if not (0.0 < self.offer_distance_m <= 0.3 and self.min_clearance_m >= 0.0):
            raise ConfigError(
                "HandoverConfig: offer_distance_m in (0, 0.3] m and min_clearance_m >= 0 "
                f"required, got {self.offer_distance_m}, {self.min_clearance_m}"
            )
        if not (self.offer_grip_force_n > 0 and self.person_lost_s > 0):
            raise ConfigError(f"HandoverConfig: grip force and person_lost_s must be > 0: {self}")
