"""Watch the object in the robot's hand for a person's pull [004 §6.2].

The model tracker follows the held object in the hand camera and the slip monitor
thresholds the change of the hand-object transform on its estimates; the hand-over
mission opens the hand on the slip it reports. :class:`HeldObjectWatch` is one such
watch, started when the object is offered.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from servo.geometry.se3 import invert
from servo.grasp.gripper import gripper_occluders
from servo.interfaces import CameraFrame, ModelTracker, Observation, SlipMonitor, TrackStatus
from servo.mission.handover_config import HandoverConfig


def held_frame(obs: Observation, camera: str) -> CameraFrame:
    """The hand camera's frame as the model tracker sees the held object: the gripper as
    a known occluder (it hides part of the object and brings edges of its own;
    servo.grasp.gripper), and the camera placed in the hand's frame (the hand-eye
    calibration), not the base's: the tracker's filter, which takes its frame's objects
    to rest, then holds the object still in the hand while the arm moves."""
    frame = obs.frames[camera]
    T_ee_cam = invert(obs.T_base_ee) @ frame.T_base_cam
    occluders = gripper_occluders(invert(T_ee_cam), obs.gripper_opening)
    return replace(frame, T_base_cam=T_ee_cam, occluders=occluders)


class HeldObjectWatch:
    """The model tracker on the held object ``target`` and the slip monitor on its
    estimates, from the offer on.

    A pull moves the object faster than the tracker's motion model lets a held object
    move, and its frames are refused as outliers just when the object starts to slide.
    So a track lost while the monitor watches is started again at once, from where the
    tracker last measured the object if that lies within ``restart_within_m`` of where
    the last two OK estimates put it now (at rest in the hand, or sliding on at their
    speed), else from there; and for up to ``coast_frames`` frames after an OK one,
    where the restart is not OK, the lost track's measurement, if that near, still goes
    to the monitor (consistent with the object's motion in the hand).
    """

    def __init__(
        self,
        tracker: ModelTracker,
        monitor: SlipMonitor,
        target: str,
        camera: str,
        config: HandoverConfig,
    ) -> None:
        self.tracker, self.monitor, self.target = tracker, monitor, target
        self.camera, self.config = camera, config
        self._monitoring = False
        # the held object's last two OK estimates in the hand: (t [s], T_ee_obj (4, 4))
        self._estimates: list[tuple[float, np.ndarray]] = []
        self._coasted = 0  # lost frames since the last OK one that went to the monitor

    def start(self, obs: Observation, T_ee_obj: np.ndarray) -> None:
        """Start the tracker on the object held at T_ee_obj (4, 4), the grasp's."""
        frame = held_frame(obs, self.camera)
        self.tracker.start(frame, self.target, invert(frame.T_base_cam) @ T_ee_obj)

    def pulled(self, obs: Observation, t: float) -> bool:
        """Track the held object into ``obs`` (time t [s]); whether the monitor reports
        a slip (the person's pull)."""
        c = self.config
        frame = held_frame(obs, self.camera)
        track = self.tracker.update(frame)
        T_ee_obj = frame.T_base_cam @ track.T_cam_obj  # the frame's base is the hand
        ok = track.status is TrackStatus.OK
        if not ok and self._monitoring:
            expected = self._expected(t)
            near = np.linalg.norm(T_ee_obj[:3, 3] - expected[:3, 3]) <= c.restart_within_m
            T_cam_from = invert(frame.T_base_cam) @ (T_ee_obj if near else expected)
            started = self.tracker.start(frame, self.target, T_cam_from)
            if started.status is TrackStatus.OK:
                ok, T_ee_obj = True, frame.T_base_cam @ started.T_cam_obj
            elif near and self._coasted < c.coast_frames:  # the measurement itself
                self._coasted += 1
            else:
                self._coasted = c.coast_frames  # until the next OK frame
                return False
        elif not ok:
            return False
        if ok:  # the motion in the hand is read from OK estimates alone
            self._coasted = 0
            self._estimates = [*self._estimates[-1:], (t, T_ee_obj)]
        if not self._monitoring:
            self.monitor.start(T_ee_obj)
            self._monitoring = True
            return False
        return self.monitor.update(T_ee_obj).slipping

    def _expected(self, t: float) -> np.ndarray:
        """(4, 4) where the last two OK estimates put the object in the hand at t [s]: the
        last one moved on at their speed, by ``restart_within_m`` at most."""
        t1, T1 = self._estimates[-1]
        T = T1.copy()
        if len(self._estimates) == 2:
            t0, T0 = self._estimates[0]
            step = (T1[:3, 3] - T0[:3, 3]) * (t - t1) / max(t1 - t0, 1e-6)
            reach = np.linalg.norm(step)
            limit = self.config.restart_within_m
            T[:3, 3] += step if reach <= limit else step * limit / reach
        return T
