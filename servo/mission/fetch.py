"""The fetch mission of [004 §2] and [004 §6.1] as a state machine.

recognise -> transport -> initialise pose -> align (PBVS to the pre-grasp)
-> grasp (approach, close) -> lift -> drive away -> done.

Each phase has a timeout and each failure a reason, so an evaluation can say
why an episode failed. A lost 2-D track during transport is a status: the
robot stops and searches the whole image for the target [004 §4.4.1],
then, lost close up, backs off, and turns towards the side it was last seen
on, re-detecting all the while.
The mission sees only Observations (images with calibration, joints,
odometry) and the object model; its perception modules come in behind the
Protocols of servo.interfaces.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from servo.control.coarse import transport_command
from servo.control.ibvs import ibvs_twist, model_features
from servo.control.pbvs import pbvs_error, pbvs_twist
from servo.geometry.se3 import invert
from servo.grasp.grasps import Grasp, choose_grasp
from servo.interfaces import (
    Command,
    Detection,
    ModelTracker,
    ObjectDetector,
    Observation,
    PoseInitializer,
    Track2D,
    Tracker2D,
    TrackStatus,
    TwistFrame,
    WindowRefiner,
)
from servo.mission.common import ModelMission, gripper_settled, projected_window
from servo.mission.fetch_config import (
    SERVO_LAWS,
    FailureReason,
    FetchConfig,
    FetchStatus,
    Phase,
)
from servo.perception import Perception
from servo.recognition.segmentation import SegmentationRefiner

__all__ = [
    "SERVO_LAWS",
    "FailureReason",
    "FetchConfig",
    "FetchMission",
    "FetchStatus",
    "Phase",
    "projected_window",
]


class FetchMission(ModelMission):
    """Fetch ``target`` with the given perception modules; call step(obs) every period.

    Args:
        target: prop name (its object model gives size and grasps).
        detector, tracker, pose_initializer, model_tracker: perception modules.
        camera: name of the eye-in-hand camera in the observations.
    """

    def __init__(
        self,
        target: str,
        detector: ObjectDetector,
        tracker: Tracker2D,
        pose_initializer: PoseInitializer,
        model_tracker: ModelTracker,
        config: FetchConfig | None = None,
        camera: str = "hand",
        window_refiner: WindowRefiner | None = None,
    ) -> None:
        super().__init__(target, camera, Phase.RECOGNISE, detector, pose_initializer, model_tracker)
        self.tracker = tracker
        self.config = config or FetchConfig()
        grow = self.config.tighten_window_grow
        if window_refiner is None and grow is not None:  # the default: colour segmentation
            window_refiner = SegmentationRefiner(grow)
        self.window_refiner = window_refiner
        self.failure: FailureReason | None = None
        self.failure_phase: Phase | None = None
        self.detection: Detection | None = None
        self.track: Track2D | None = None
        self.T_cam_obj: np.ndarray | None = None
        self.pose_error: np.ndarray | None = None
        self.reinitialisations = 0
        self._lost_since: float | None = None
        self._T_base_obj_good: np.ndarray | None = None  # the last confirmed estimate
        self._T_base_obj_guess: np.ndarray | None = None  # the last initial pose
        self.grasp: Grasp | None = None
        self._T_base_obj: np.ndarray | None = None
        self._T_odom_base_lift: np.ndarray | None = None
        self._tracking = False
        self._lost_at: float | None = None  # when the 2-D track was last lost [s]
        self._detected_at = -math.inf  # when the detector last searched [s]
        self._seen_distance = math.inf  # the 2-D track's last range from the base [m]
        self._seen_side = 1.0  # sign of its last bearing in the base frame (+: left)
        self._closing_since: float | None = None
        self._opening_history: list[float] = []
        self._confirmed = False  # the model track was OK since its last start
        self._look_again_until: float | None = None  # backing the camera off until [s]

    @classmethod
    def from_perception(
        cls, target: str, perception: Perception, config: FetchConfig | None = None
    ) -> FetchMission:
        """The mission on ``perception``'s detector, 2-D tracker, pose initialiser, model
        tracker and window refiner (FetchConfig.tighten_window_grow's where it has none)."""
        p = perception
        return cls(
            target, p.detector, p.tracker, p.pose_init, p.model_tracker, config,
            window_refiner=p.window_refiner,
        )  # fmt: skip

    # --------------------------------------------------------------- control
    @property
    def finished(self) -> bool:
        return self.phase in (Phase.DONE, Phase.FAILED)

    def status(self) -> FetchStatus:
        return FetchStatus(
            self.phase,
            self.failure,
            self.failure_phase,
            dict(self.durations),
            self.detection,
            self.track,
            self.T_cam_obj,
            self.pose_error,
            None if self.grasp is None else self.grasp.name,
        )

    def _fail(self, reason: FailureReason) -> Command:
        self.failure, self.failure_phase = reason, self.phase
        self._enter(Phase.FAILED)
        return Command(gripper_closure=None)

    def step(self, obs: Observation) -> Command:
        """The command for this control period."""
        self._t = obs.t
        if self.finished:
            return Command()
        budget = self.config.timeouts.get(self.phase)
        if budget is not None and self._t - self._phase_start > budget:
            reason = {
                Phase.RECOGNISE: FailureReason.NOT_FOUND,
                Phase.TRANSPORT: FailureReason.LOST_TRACK
                if not self._tracking
                else FailureReason.TIMEOUT,
            }.get(self.phase, FailureReason.TIMEOUT)
            return self._fail(reason)
        handler = {
            Phase.RECOGNISE: self._recognise,
            Phase.TRANSPORT: self._transport,
            Phase.INIT_POSE: self._init_pose,
            Phase.ALIGN: self._align,
            Phase.GRASP: self._grasp,
            Phase.LIFT: self._lift,
            Phase.DRIVE_AWAY: self._drive_away,
        }[self.phase]
        return handler(obs)

    # ---------------------------------------------------------------- phases
    def _search(self, side: float = 1.0) -> Command:
        return Command(
            base_twist=np.array([0.0, 0.0, side * self.config.search_turn_rate]),
            gripper_closure=0.0,
        )

    def _search_after_loss(self) -> Command:
        """Hold still, back off if the object was lost close up, then turn towards it."""
        c = self.config
        since = self._t - (self._lost_at if self._lost_at is not None else self._t)
        if since < c.search_hold_s:
            return Command(base_twist=np.zeros(3), gripper_closure=0.0)
        if self._seen_distance < c.transport.standoff + c.search_backoff_m:
            backoff_s = c.search_backoff_m / c.search_backoff_speed
            if since < c.search_hold_s + backoff_s:
                return Command(
                    base_twist=np.array([-c.search_backoff_speed, 0.0, 0.0]), gripper_closure=0.0
                )
        return self._search(self._seen_side)

    def _acquire(self, frame) -> bool:
        """Detect the target and (re)start the 2-D tracker on it; False if not seen
        (or not looked for: the detector runs once per ``search_detect_period_s``)."""
        if self._t - self._detected_at < self.config.search_detect_period_s - 1e-9:
            return False
        self._detected_at = self._t
        detection = self.detector.detect(frame, self.target)
        if detection is None:
            return False
        self.detection = detection
        self.tracker.start(frame, detection)
        self._tracking = True
        return True

    def _recognise(self, obs: Observation) -> Command:
        if not self._acquire(obs.frames[self.camera]):
            return self._search()
        self._enter(Phase.TRANSPORT)
        return Command(gripper_closure=0.0)

    def _transport(self, obs: Observation) -> Command:
        frame = obs.frames[self.camera]
        # After a loss the robot has stopped to search: re-detect first.
        if not self._tracking and not self._acquire(frame):
            return self._search_after_loss()
        track = self.tracker.update(frame)
        self.track = track
        if track.status is TrackStatus.LOST:
            self._tracking, self._lost_at = False, self._t
            return self._search_after_loss()
        base, cam_twist, done, distance = transport_command(
            frame.camera,
            frame.T_base_cam,
            track.position,
            track.window[3],
            self.model.height,
            self.config.transport,
        )
        self._seen_distance = distance
        if base[2] != 0.0:
            self._seen_side = math.copysign(1.0, base[2])  # the turn's sign is the bearing's
        if done:
            self.detection = Detection(self.target, track.window, 1.0)
            self._enter(Phase.INIT_POSE)
            return Command(gripper_closure=0.0)
        return Command(
            base_twist=base, arm_twist=cam_twist, arm_frame=TwistFrame.CAMERA, gripper_closure=0.0
        )

    def _init_pose(self, obs: Observation) -> Command:
        if self._look_again_until is not None and self._t < self._look_again_until:
            back = np.zeros(6)
            back[2] = -self.config.look_again_speed  # along the optical axis, away
            return Command(arm_twist=back, arm_frame=TwistFrame.CAMERA, gripper_closure=0.0)
        self._look_again_until = None
        frame = obs.frames[self.camera]
        # From each window the object may be in (the detector's, the last track's), the
        # first pose the image's edges confirm; else the first pose found, unconfirmed
        # (object partly out of view: ALIGN holds until it tracks, or looks again).
        kept, started = None, None
        for detection in self._init_detections(frame):
            T_cam_obj, confirmed = self._start_model_track_status(frame, detection)
            if T_cam_obj is None:
                continue
            started = T_cam_obj
            if confirmed or kept is None:
                kept = (T_cam_obj, confirmed)
            if confirmed:
                break
        if kept is None:
            return Command(gripper_closure=0.0)  # retried until the phase times out
        T_cam_obj, self._confirmed = kept
        if started is not T_cam_obj:  # the tracker last started on another window's pose
            self.model_tracker.start(frame, self.target, T_cam_obj)
        T_base_obj = frame.T_base_cam @ T_cam_obj
        if self._confirmed:
            self._T_base_obj_good = T_base_obj
        self._T_base_obj_guess = T_base_obj
        self.T_cam_obj = T_cam_obj
        self.grasp = choose_grasp(self.grasps, T_base_obj, obs.T_base_ee)
        if self.grasp is None:
            return self._fail(FailureReason.NO_FEASIBLE_GRASP)
        self._enter(Phase.ALIGN)
        return Command(gripper_closure=0.0)

    def _init_detections(self, frame) -> Iterator[Detection]:
        """The windows the pose is initialised from, in order: the detector's (where it
        finds the object: close up it often does not), then the last 2-D track's or,
        initialising again after the model track was lost, the object's box at its last
        good estimate, tightened onto the whole object (FetchConfig.tighten_window_grow;
        the detector's own windows are not: tightened, a box that fits can take in a
        neighbour of the object's colours). A detector's window may hold only part of
        the object; the other is made and tried only where the first gives no confirmed
        pose."""
        found = self.detector.detect(frame, self.target)
        if found is not None:
            yield found
        fallback = self._fallback_detection(frame)  # only where the first is not confirmed
        if fallback is not None and (
            found is None or not np.allclose(found.window, fallback.window, atol=2.0)
        ):
            yield fallback

    def _fallback_detection(self, frame) -> Detection | None:
        """The last 2-D track's window, or the last good estimate's box, tightened."""
        seed = self.detection
        if seed is None:
            return None
        if self._T_base_obj_good is not None:
            T_cam_obj = invert(frame.T_base_cam) @ self._T_base_obj_good
            window = projected_window(frame.camera, T_cam_obj, self.model.outline_points(8))
            seed = seed if window is None else Detection(self.target, window, 1.0)
        refined = None if self.window_refiner is None else self.window_refiner.refine(frame, seed)
        return seed if refined is None else Detection(self.target, refined.window, seed.confidence)

    def _align(self, obs: Observation) -> Command:
        """PBVS on the model tracker's pose to the pre-grasp [004 eqs. 30–37].

        A lost model track (the object leaves the close hand camera's view,
        an occlusion) is bridged with the last good estimate in the base
        frame, the object being static on the table; lost for longer than
        ``reinit_after_lost_s`` the pose is initialised again [004 §5],
        a few times at most. A track never OK since its start (its initial pose
        not confirmed by the image's edges) is not servoed on: the arm holds, and
        after ``unconfirmed_reinit_s`` the camera backs off and the pose is
        initialised again.
        """
        frame = obs.frames[self.camera]
        track = self.model_tracker.update(frame)
        if track.status is TrackStatus.LOST:
            if self._lost_since is None:
                self._lost_since = self._t
            lost_s = self._t - self._lost_since
            if not self._confirmed:  # an initial pose the edges never confirmed: hold
                self.T_cam_obj = invert(frame.T_base_cam) @ self._T_base_obj_guess
                if lost_s > self.config.unconfirmed_reinit_s:
                    return self._reinitialise(look_again=True)
                return Command(arm_twist=np.zeros(6), arm_frame=TwistFrame.EE, gripper_closure=0.0)
            if lost_s > self.config.reinit_after_lost_s:
                return self._reinitialise(look_again=False)
            T_base_obj = self._T_base_obj_good
        else:
            self._lost_since = None
            T_base_obj = self._T_base_obj_good = frame.T_base_cam @ track.T_cam_obj
            if not self._confirmed:  # confirmed now: the grasp from the confirmed pose
                self._confirmed = True
                grasp = choose_grasp(self.grasps, T_base_obj, obs.T_base_ee)
                self.grasp = grasp or self.grasp
        self.T_cam_obj = invert(frame.T_base_cam) @ T_base_obj
        target = T_base_obj @ self.grasp.T_obj_pregrasp
        if self.config.servo == "ibvs":
            command = self._ibvs_command(obs, frame, target)
            e = pbvs_error(obs.T_base_ee, target)
        else:
            twist, e = pbvs_twist(obs.T_base_ee, target, self.config.pbvs)
            command = Command(arm_twist=twist, arm_frame=TwistFrame.EE, gripper_closure=0.0)
        self.pose_error = e
        if self.config.align_convergence.reached(e):
            # Look, then move: the object is static, so the last estimate fixes
            # the approach in the base frame (the hand camera is too close to
            # see the whole object from the grasp pose).
            self._T_base_obj = T_base_obj
            self._enter(Phase.GRASP)
        return command

    def _reinitialise(self, look_again: bool) -> Command:
        """Back to INIT_POSE (failing after max_reinitialisations); look_again: the camera
        first backs off along its optical axis (FetchConfig.look_again_backoff_m)."""
        self.reinitialisations += 1
        if self.reinitialisations > self.config.max_reinitialisations:
            return self._fail(FailureReason.TRACK_LOST_IN_ALIGN)
        self._lost_since = None
        if look_again:
            c = self.config
            self._look_again_until = self._t + c.look_again_backoff_m / c.look_again_speed
        self._enter(Phase.INIT_POSE)
        return Command(gripper_closure=0.0)

    def _ibvs_command(self, obs: Observation, frame, T_base_ee_goal: np.ndarray) -> Command:
        """IBVS [004 eqs. 38–39] on the model's outline points placed by the estimated pose.

        The desired features are where those points appear from the camera
        when the gripper is at the pre-grasp (hand-eye calibration: the
        camera's pose in the gripper frame, T_ee_cam); the features need not
        be visible, they come from the model pose.
        """
        T_ee_cam = invert(obs.T_base_ee) @ frame.T_base_cam
        T_cam_obj = self.T_cam_obj
        T_cam_obj_goal = invert(T_base_ee_goal @ T_ee_cam) @ frame.T_base_cam @ T_cam_obj
        points = self.model.outline_points(8)
        f, z = model_features(T_cam_obj, points)
        f_goal, z_goal = model_features(T_cam_obj_goal, points)
        twist, _ = ibvs_twist(f, z, f_goal, z_goal, self.config.ibvs)
        return Command(arm_twist=twist, arm_frame=TwistFrame.CAMERA, gripper_closure=0.0)

    def _grasp(self, obs: Observation) -> Command:
        target = self._T_base_obj @ self.grasp.T_obj_ee
        twist, e = pbvs_twist(obs.T_base_ee, target, self.config.pbvs)
        self.pose_error = e
        if self._closing_since is None:
            if self.config.approach_convergence.reached(e):
                self._closing_since = self._t
            return Command(
                arm_twist=twist,
                arm_frame=TwistFrame.EE,
                gripper_closure=0.0,
                grip_force=self.config.grip_force,
            )
        self._opening_history.append(obs.gripper_opening)
        if gripper_settled(self._t, self._closing_since, self._opening_history):
            if obs.gripper_opening < self.config.missed_opening:
                return self._fail(FailureReason.GRASP_MISSED)
            self._enter(Phase.LIFT)
        return Command(gripper_closure=1.0, grip_force=self.config.grip_force)

    def _lift(self, obs: Observation) -> Command:
        target = self._T_base_obj @ self.grasp.T_obj_ee
        target = target.copy()
        target[2, 3] += self.config.lift_height
        twist, e = pbvs_twist(obs.T_base_ee, target, self.config.pbvs)
        self.pose_error = e
        if obs.gripper_opening < self.config.missed_opening:
            return self._fail(FailureReason.DROPPED)
        if np.linalg.norm(e[:3]) < 5e-3:
            self._T_odom_base_lift = obs.T_odom_base
            self._enter(Phase.DRIVE_AWAY)
        return Command(arm_twist=twist, arm_frame=TwistFrame.EE, gripper_closure=1.0)

    def _drive_away(self, obs: Observation) -> Command:
        if obs.gripper_opening < self.config.missed_opening:
            return self._fail(FailureReason.DROPPED)
        moved = invert(self._T_odom_base_lift) @ obs.T_odom_base
        if np.linalg.norm(moved[:2, 3]) >= self.config.drive_away_distance:
            self._enter(self._after_drive_away())
            return Command(gripper_closure=1.0)
        return Command(
            base_twist=np.array([-self.config.drive_away_speed, 0.0, 0.0]), gripper_closure=1.0
        )

    def _after_drive_away(self) -> Phase:
        """The phase that follows the drive away (a mission that goes on overrides it)."""
        return Phase.DONE
