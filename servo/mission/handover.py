"""Fetch, then hand the object to a tracked person [004 §6.1, Fig. 16], [004 §6.2].

After the fetch (recognise ... lift, drive away: servo.mission.fetch) the robot

    find_person -> approach_person -> offer -> retreat -> done

* **find_person**: the human tracker runs on the room's calibrated cameras until it
  reports the person (their joints and right palm, room frame).
* **approach_person**: the base drives to a stand-off in front of them
  (``standoff_m`` from the pelvis), never planned nearer than ``min_clearance_m``
  to the tracked body, while the arm brings the held object near the base.
* **offer**: PBVS with feed-forward [004 eqs. 30–37] brings the held object
  ``offer_distance_m`` in front of the tracked palm, then holds it still for the
  hand to come (following a hand that moves away); near the palm the grip eases to
  ``offer_grip_force_n`` and the visual slip monitor (servo.grasp.VisualSlipMonitor
  on the model tracker's estimates of the hand-object transform) watches for the
  person's pull: the slip monitor's ``release`` reaction [004 §6.2] opens the hand.
* **retreat**: the fingers open just clear of the object, the hand backs off along
  its approach axis, the base backs away.

The room cameras' poses are given in the room frame (their calibration), and the
robot knows where its odometry frame lies in the room (``T_room_odom``: its map
registration, as a localisation would give it); nothing else of the room is known.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from servo.control.pbvs import pbvs_error, pbvs_twist
from servo.errors import ConfigError
from servo.geometry.boxes import OrientedBox
from servo.geometry.se3 import invert
from servo.grasp.slip import VisualSlipMonitor
from servo.interfaces import (
    Command,
    HumanPose,
    HumanTracker,
    Observation,
    SlipMonitor,
    TrackStatus,
    TwistFrame,
)
from servo.mission.fetch import FailureReason, FetchMission, Phase
from servo.mission.handover_config import HandoverConfig
from servo.mission.held_watch import HeldObjectWatch
from servo.perception import Perception

__all__ = ["BODY_JOINTS", "HANDOVER_PHASES", "HandoverConfig", "HandoverMission"]

HANDOVER_PHASES = (Phase.FIND_PERSON, Phase.APPROACH_PERSON, Phase.OFFER, Phase.RETREAT)
PALM = "rpalm"  # the HumanPose joint name of the right palm, the hand the person reaches with
ROOT = "root"  # ... and of the pelvis
# The joints of the trunk, head and legs: the body the base keeps its distance from
# (those of them the tracker reports).
BODY_JOINTS = ("root", "thorax", "head", "lfemur", "ltibia", "lfoot", "rfemur", "rtibia", "rfoot")


def _horizontal_unit(v: np.ndarray) -> np.ndarray:
    u = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(u)
    if n < 1e-6:
        raise ConfigError("hand-over: the person stands where the robot is")
    return u / n


def _fingers_across(R_base_ee: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The hand's orientation (3, 3) turned about the vertical so that its fingers close
    across ``u`` (3,), the direction the person's hand comes from (the fingers then
    stay beside the object's face the hand takes, not in the hand's way): the smaller
    of the two turns that make the closing axis (the hand's x) perpendicular to u."""
    x = R_base_ee[:, 0]
    side = np.cross([0.0, 0.0, 1.0], u)  # horizontal, perpendicular to u
    best = None
    for target in (side, -side):
        turn = math.atan2(np.cross(x, target)[2], x[:2] @ target[:2])
        if best is None or abs(turn) < abs(best):
            best = turn
    c, s = math.cos(best), math.sin(best)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ R_base_ee


class HandoverMission(FetchMission):
    """Fetch ``target`` and hand it to the person the human tracker follows.

    Args:
        target, detector, tracker, pose_initializer, model_tracker: as FetchMission.
        human_tracker: a HumanTracker reporting at least the joints ``root`` and
            ``rpalm`` in the room frame.
        room_cameras: the observations' cameras it looks through (none for a tracker
            that needs no images, e.g. an oracle: nothing is rendered for it).
        T_room_odom: (4, 4) the odometry frame in the room.
        slip_monitor: watches the hand-object transform while offering.
        window_refiner: as FetchMission's.
    """

    def __init__(
        self,
        target: str,
        detector,
        tracker,
        pose_initializer,
        model_tracker,
        human_tracker: HumanTracker,
        room_cameras: tuple[str, ...],
        T_room_odom: np.ndarray,
        slip_monitor: SlipMonitor | None = None,
        config: HandoverConfig | None = None,
        camera: str = "hand",
        window_refiner=None,
    ) -> None:
        self.handover = config or HandoverConfig()
        super().__init__(
            target, detector, tracker, pose_initializer, model_tracker, self.handover.fetch, camera,
            window_refiner,
        )  # fmt: skip
        T = np.asarray(T_room_odom, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"HandoverMission: T_room_odom must be a finite (4, 4) pose, got {T}")
        self.human_tracker = human_tracker
        self.room_cameras = tuple(room_cameras)
        self.T_room_odom = T
        self.monitor = slip_monitor or VisualSlipMonitor()
        self.person: HumanPose | None = None  # the last OK report
        self.palm_room: np.ndarray | None = None  # the last tracked palm, room frame [m]
        self.released_at: float | None = None
        self.offered_at: float | None = None
        self.person_seen_at: float | None = None  # the last OK report's time [s]
        self._palm_velocity = np.zeros(3)  # base frame [m/s]
        self._last_palm: tuple[float, np.ndarray] | None = None  # (t, odom position)
        self._offer_rotation: np.ndarray | None = None
        self._T_ee_obj: np.ndarray | None = None  # from the grasp
        self._approach_u: np.ndarray | None = None  # odom, from the person towards the robot
        self._watch: HeldObjectWatch | None = None  # the held object, from the offer on
        self._offer_point: np.ndarray | None = None  # where the object is held out (odom)
        self._palm_at_offer: np.ndarray | None = None  # the palm then (odom)
        self._best_offer_error, self._improved_at = math.inf, 0.0
        self._release_closure = 0.0
        self._retreat_from: np.ndarray | None = None
        self._retreat_goal: np.ndarray | None = None

    @classmethod
    def from_perception(
        cls,
        target: str,
        perception: Perception,
        room_cameras: tuple[str, ...],
        T_room_odom: np.ndarray,
        config: HandoverConfig | None = None,
    ) -> HandoverMission:
        """The mission on every module of ``perception``: the fetch's, the slip monitor
        (the visual one where it has none) and the human tracker."""
        p = perception
        if p.human_tracker is None:
            raise ConfigError(
                "HandoverMission.from_perception: the perception has no human_tracker"
            )
        return cls(
            target, p.detector, p.tracker, p.pose_init, p.model_tracker, p.human_tracker,
            room_cameras, T_room_odom, p.slip_monitor, config, window_refiner=p.window_refiner,
        )  # fmt: skip

    def begin_handover(self, grasp, t: float) -> None:
        """Skip the fetch: the hand holds the target by ``grasp`` (servo.grasp.Grasp) at
        time ``t`` [s]; the next step looks for the person (a robot that already holds
        the object, scripted tests)."""
        self.grasp, self._t = grasp, t
        self._phase_start = t
        self._enter(self._after_drive_away())

    # ------------------------------------------------------------- plumbing
    def cameras(self) -> tuple[str, ...]:
        """The cameras this mission's next step looks through (only those are rendered):
        the room's from the drive away on (its end's observation is find_person's first)."""
        watching = (Phase.DRIVE_AWAY, Phase.FIND_PERSON, Phase.APPROACH_PERSON, Phase.OFFER)
        return (self.camera, *self.room_cameras) if self.phase in watching else (self.camera,)

    def step(self, obs: Observation) -> Command:
        if self.phase not in HANDOVER_PHASES:
            return super().step(obs)
        self._t = obs.t
        budget = self.handover.timeouts.get(self.phase)
        if budget is not None and self._t - self._phase_start > budget:
            reason = {
                Phase.FIND_PERSON: FailureReason.PERSON_NOT_FOUND,
                Phase.OFFER: FailureReason.NOT_TAKEN,
            }.get(self.phase, FailureReason.TIMEOUT)
            return self._fail(reason)
        if obs.gripper_opening < self.config.missed_opening and self.phase is not Phase.RETREAT:
            return self._fail(FailureReason.DROPPED)
        handler = {
            Phase.FIND_PERSON: self._find_person,
            Phase.APPROACH_PERSON: self._approach_person,
            Phase.OFFER: self._offer,
            Phase.RETREAT: self._retreat,
        }[self.phase]
        return handler(obs)

    def _after_drive_away(self) -> Phase:
        """Backed off the table with the object: look for the person."""
        self._T_ee_obj = invert(self.grasp.T_obj_ee)
        return Phase.FIND_PERSON

    def _track_person(self, obs: Observation) -> bool:
        """Update the human tracker; True when it reports the person (OK) this step."""
        pose = self.human_tracker.update(self._room_frames(obs))
        if pose.status is TrackStatus.LOST:
            return False
        palm = pose.positions_of([PALM])[0]
        T_odom_room = invert(self.T_room_odom)
        palm_odom = T_odom_room[:3, :3] @ palm + T_odom_room[:3, 3]
        if self._last_palm is not None and self._t > self._last_palm[0]:
            dt = self._t - self._last_palm[0]
            v_odom = (palm_odom - self._last_palm[1]) / dt
            v_base = obs.T_odom_base[:3, :3].T @ v_odom
            a = min(1.0, dt / self.handover.palm_velocity_time_constant_s)
            self._palm_velocity = (1 - a) * self._palm_velocity + a * v_base
        self._last_palm = (self._t, palm_odom)
        self.person, self.palm_room = pose, palm
        self.person_seen_at = self._t
        return True

    def _room_frames(self, obs: Observation) -> dict:
        """The room cameras' frames of this step (a busy tracker's may be left unrendered:
        it would not look at them), the held object added to their known occluders: the
        robot knows its grasp and the object's model, as it knows its own links."""
        frames = {n: obs.frames[n] for n in self.room_cameras if n in obs.frames}
        if not frames or self._T_ee_obj is None:
            return frames
        T_room_obj = self.T_room_odom @ obs.T_odom_base @ obs.T_base_ee @ self._T_ee_obj
        held = OrientedBox(T_room_obj, self.model.half_extents)
        return {
            n: replace(f, occluders=(*f.occluders, held.moved(invert(f.T_base_cam))))
            for n, f in frames.items()
        }

    def _in_base(self, obs: Observation, p_room: np.ndarray) -> np.ndarray:
        T_base_room = invert(obs.T_odom_base) @ invert(self.T_room_odom)
        return T_base_room[:3, :3] @ p_room + T_base_room[:3, 3]

    def _person_lost(self) -> bool:
        seen = self.person_seen_at
        return seen is None or self._t - seen > self.handover.person_lost_s

    def _hold(self, force: float | None = None) -> Command:
        return Command(gripper_closure=1.0, grip_force=force or self.config.grip_force)

    # ---------------------------------------------------------------- phases
    def _find_person(self, obs: Observation) -> Command:
        if not self._track_person(obs):
            return self._hold()
        self._enter(Phase.APPROACH_PERSON)
        return self._hold()

    def _approach_person(self, obs: Observation) -> Command:
        """The base to ``standoff_m`` from the person's pelvis, facing them, the bumper
        never planned nearer than ``min_clearance_m`` to the body; meanwhile the arm
        brings the held object to ``carry_point_m`` (base frame), near the robot."""
        if not self._track_person(obs):
            if self._person_lost():
                return self._fail(FailureReason.PERSON_LOST)
            return self._hold()
        h = self.handover
        root = self._in_base(obs, self.person.positions_of([ROOT])[0])
        if self._approach_u is None:  # fixed once: from the person towards the robot (odom)
            self._approach_u = obs.T_odom_base[:3, :3] @ _horizontal_unit(-root)
            self._offer_rotation = _fingers_across(obs.T_base_ee[:3, :3], _horizontal_unit(-root))
        u = obs.T_odom_base[:3, :3].T @ self._approach_u  # in the base frame now
        goal = root + h.standoff_m * u
        short = self._clearance_needed() - self._body_distance(obs, goal)
        if short > 0:  # never plan into the person's space
            goal = goal + short * u
        e_xy = goal[:2]
        yaw_error = math.atan2(-u[1], -u[0])  # the base's x axis onto the person
        carry = np.eye(4)
        carry[:3, :3] = self._offer_rotation
        carry[:3, 3] = np.asarray(h.carry_point_m) - self._offer_rotation @ self._T_ee_obj[:3, 3]
        arm, e_arm = pbvs_twist(obs.T_base_ee, carry, h.pbvs)
        self.pose_error = e_arm
        arrived = np.linalg.norm(e_xy) < h.arrive_m and abs(yaw_error) < h.arrive_rad
        if arrived and np.linalg.norm(e_arm[:3]) < h.offer_tolerance_m:
            self._enter(Phase.OFFER)
            return self._hold()
        v = h.base_gain * e_xy
        speed = np.linalg.norm(v)
        if speed > h.base_max_speed:
            v *= h.base_max_speed / speed
        wz = float(np.clip(h.base_gain * 1.5 * yaw_error, -h.base_max_turn, h.base_max_turn))
        return Command(
            base_twist=np.array([v[0], v[1], wz]),
            arm_twist=arm,
            arm_frame=TwistFrame.EE,
            gripper_closure=1.0,
        )

    def _palm_out(self) -> bool:
        """The person holds the hand out: the palm ``palm_out_m`` ahead of the pelvis."""
        root = self.person.positions_of([ROOT])[0]
        return float(np.hypot(*(self.palm_room - root)[:2])) >= self.handover.palm_out_m

    def _offer(self, obs: Observation) -> Command:
        """Servo the object to its offer point in front of the tracked palm (PBVS with
        the palm's velocity fed forward); there, hold it still for the hand to come
        (a hand that moves off again is followed anew). Near the palm the grip eases
        and the slip monitor watches for the pull."""
        h = self.handover
        tracked = self._track_person(obs)
        if not tracked and self._person_lost():
            return self._fail(FailureReason.PERSON_LOST)
        if self.offered_at is None and not self._palm_out():
            return self._hold()  # waiting for the person to hold the hand out
        palm = self._in_base(obs, self.palm_room)
        u = _horizontal_unit(-palm)  # from the palm towards the robot
        T_base_odom = invert(obs.T_odom_base)
        if self._offer_point is not None:  # held still, unless the hand went elsewhere
            offer = T_base_odom[:3, :3] @ self._offer_point + T_base_odom[:3, 3]
            palm_then = T_base_odom[:3, :3] @ self._palm_at_offer + T_base_odom[:3, 3]
            if np.linalg.norm(palm - palm_then) > h.follow_again_m:  # the hand went elsewhere
                self._offer_point = None
        moving = self._offer_point is None
        if moving:
            # below a palm held high, the hand's wrist keeps out of its way: farther out
            short = min(0.5 * max(0.0, palm[2] + h.offer_height_m - h.max_offer_height_m), 0.08)
            offer = palm + (h.offer_distance_m + short) * u
            offer[2] = min(palm[2] + h.offer_height_m, h.max_offer_height_m)
        goal = np.eye(4)
        goal[:3, :3] = self._offer_rotation
        goal[:3, 3] = offer - self._offer_rotation @ self._T_ee_obj[:3, 3]
        e = pbvs_error(obs.T_base_ee, goal)
        base = self._creep(obs, e) if moving else np.zeros(3)
        # feed-forward: the palm's velocity, less the base's own (the arm moves on the base)
        palm_v = self._palm_velocity if tracked and moving else np.zeros(3)
        v_ff = palm_v - np.array([*base[:2], 0.0])
        twist, e = pbvs_twist(obs.T_base_ee, goal, h.pbvs, feed_forward=[*v_ff, 0, 0, 0])
        self.pose_error = e
        if moving:
            error = float(np.linalg.norm(e[:3]))
            if error < self._best_offer_error - 0.005:
                self._best_offer_error, self._improved_at = error, self._t
            stalled = self._t - self._improved_at > h.offer_stall_s  # as near as it gets
            if error < h.offer_tolerance_m or stalled:
                held_now = (obs.T_base_ee @ self._T_ee_obj)[:3, 3]
                self._offer_point = obs.T_odom_base[:3, :3] @ held_now + obs.T_odom_base[:3, 3]
                self._palm_at_offer = obs.T_odom_base[:3, :3] @ palm + obs.T_odom_base[:3, 3]
                self._best_offer_error = math.inf
        held = (obs.T_base_ee @ self._T_ee_obj)[:3, 3]
        if self.offered_at is None and np.linalg.norm(held - palm) < h.ease_grip_within_m:
            self.offered_at = self._t  # near the hand: ease the grip, watch for the pull
            self._watch = HeldObjectWatch(
                self.model_tracker, self.monitor, self.target, self.camera, h
            )
            self._watch.start(obs, self._T_ee_obj)
        force = h.offer_grip_force_n if self.offered_at is not None else self.config.grip_force
        if self._watch is not None and self._watch.pulled(obs, self._t):
            self.released_at = self._t
            self._retreat_from = obs.T_odom_base.copy()
            back = np.eye(4)
            back[2, 3] = -h.retreat_arm_m  # along -z of the hand: its approach axis
            self._retreat_goal = obs.T_base_ee @ back
            self._enter(Phase.RETREAT)
            self._release_closure = 1.0 - h.release_step
            return Command(gripper_closure=self._release_closure, grip_force=force)
        return Command(
            base_twist=base,
            arm_twist=twist,
            arm_frame=TwistFrame.EE,
            gripper_closure=1.0,
            grip_force=force,
        )

    def _creep(self, obs: Observation, e: np.ndarray) -> np.ndarray:
        """(3,) base twist that helps the arm towards a palm beyond its comfortable
        reach: ``base_creep_gain`` on the hand's horizontal error, never bringing the
        base centre nearer the pelvis than the clearance allows."""
        h = self.handover
        v = -h.base_creep_gain * e[:2]
        speed = np.linalg.norm(v)
        if speed > h.base_creep_speed:
            v *= h.base_creep_speed / speed
        body = self._body_in_base(obs)
        near = body[np.argmin(np.linalg.norm(body, axis=1))]
        towards = near / max(np.linalg.norm(near), 1e-6)
        if np.linalg.norm(near) <= self._clearance_needed() + 0.03 and v @ towards > 0:
            v -= (v @ towards) * towards  # only sideways, not closer
        return np.array([v[0], v[1], 0.0])

    def _clearance_needed(self) -> float:
        """The least horizontal distance [m] from the base centre to a body joint."""
        h = self.handover
        return h.base_radius_m + h.min_clearance_m + h.body_radius_m

    def _body_in_base(self, obs: Observation) -> np.ndarray:
        """(K, 2) the tracked body joints' horizontal positions in the base frame [m]."""
        P = self.person.positions_of([n for n in BODY_JOINTS if n in self.person.joint_names])
        return np.array([self._in_base(obs, p)[:2] for p in P])

    def _body_distance(self, obs: Observation, base_xy: np.ndarray) -> float:
        """The horizontal distance [m] from a base centre at ``base_xy`` (base frame)
        to the nearest tracked body joint."""
        return float(np.min(np.linalg.norm(self._body_in_base(obs) - base_xy[:2], axis=1)))

    def _retreat(self, obs: Observation) -> Command:
        """The fingers open just clear of the object (``release_clearance_m``: a wide
        opening sweeps them into the person's wrist); the hand backs off along its
        approach axis, out over the object's top; then the base backs away."""
        h = self.handover
        since = self._t - self._phase_start
        if obs.gripper_opening < self.grasp.width + h.release_clearance_m:
            self._release_closure = max(0.0, self._release_closure - h.release_step)
        closure = self._release_closure
        twist, e = pbvs_twist(obs.T_base_ee, self._retreat_goal, h.pbvs)
        if since < h.open_s:
            return Command(gripper_closure=closure)
        base = np.zeros(3)
        if np.linalg.norm(e[:3]) < h.offer_tolerance_m or since > h.open_s + h.back_off_s:
            away = _horizontal_unit(self._retreat_goal[:3, 3])
            base[:2] = -h.retreat_speed * away[:2]
        moved = invert(self._retreat_from) @ obs.T_odom_base
        if np.linalg.norm(moved[:2, 3]) >= h.retreat_base_m:
            self._enter(Phase.DONE)
            return Command(gripper_closure=closure)
        return Command(
            base_twist=base, arm_twist=twist, arm_frame=TwistFrame.EE, gripper_closure=closure
        )
