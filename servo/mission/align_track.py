"""Align and track [004 §5.4.1], [004 Figs. 13–14]: keep a constant gripper-object pose
while the object moves.

The object is seen by a fixed, calibrated camera (eye-to-hand: T_base_cam
known offline); the model tracker gives T_cam_obj. The gripper first servos
from wherever it is to the predefined pose relative to the object (the
pre-grasp of the chosen grasp), then keeps it while the object is pushed and
turned. The law is PBVS [004 eqs. 30–37] plus a feed-forward of the object's
motion: a proportional law alone lags a target moving at v by about v / K,
so the velocity of the desired gripper pose, from the object's velocity
estimated over the tracked poses (finite differences smoothed with a first
order filter, in the base frame), is added to the command.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from servo.control.pbvs import PbvsGains, pbvs_twist
from servo.errors import ConfigError
from servo.geometry.se3 import invert, so3_log
from servo.grasp.grasps import Grasp, choose_grasp
from servo.interfaces import (
    Command,
    ModelTracker,
    ObjectDetector,
    Observation,
    PoseInitializer,
    TrackStatus,
    TwistFrame,
)
from servo.mission.common import ModelMission
from servo.perception import Perception


class AlignPhase(enum.Enum):
    INIT = "init"  # detect, initialise the pose, start the model tracker
    TRACK = "track"  # servo to and keep the pose relative to the object


@dataclass(frozen=True)
class AlignTrackConfig:
    """Mission parameters.

    Attributes:
        pbvs: proportional gain and velocity limits.
        feed_forward: add the desired pose's estimated velocity to the law.
        velocity_time_constant_s: smoothing of the object's velocity estimate.
        reinit_after_lost_s: a model track lost this long is initialised again.
    """

    pbvs: PbvsGains = PbvsGains(gain=1.5, max_linear=0.2, max_angular=1.0)
    feed_forward: bool = True
    velocity_time_constant_s: float = 0.15
    reinit_after_lost_s: float = 1.0

    def __post_init__(self) -> None:
        if not (self.velocity_time_constant_s > 0 and self.reinit_after_lost_s > 0):
            raise ConfigError(f"AlignTrackConfig: time constants must be > 0, got {self}")


class AlignTrackMission(ModelMission):
    """Keep the gripper at the pre-grasp of ``target``; call step(obs) every period."""

    def __init__(
        self,
        target: str,
        detector: ObjectDetector,
        pose_initializer: PoseInitializer,
        model_tracker: ModelTracker,
        config: AlignTrackConfig | None = None,
        camera: str = "standalone",
    ) -> None:
        super().__init__(target, camera, AlignPhase.INIT, detector, pose_initializer, model_tracker)
        self.config = config or AlignTrackConfig()
        self.grasp: Grasp | None = None
        self.T_base_obj: np.ndarray | None = None
        self.pose_error: np.ndarray | None = None
        self.reinitialisations = 0
        self._velocity = np.zeros(6)  # object (v, w) in the base frame [m/s, rad/s]
        self._last: tuple[float, np.ndarray] | None = None
        self._lost_since: float | None = None

    @classmethod
    def from_perception(
        cls, target: str, perception: Perception, config: AlignTrackConfig | None = None
    ) -> AlignTrackMission:
        """The mission on ``perception``'s detector, pose initialiser and model tracker."""
        p = perception
        return cls(target, p.detector, p.pose_init, p.model_tracker, config)

    @property
    def T_obj_ee_desired(self) -> np.ndarray:
        return self.grasp.T_obj_pregrasp

    def step(self, obs: Observation) -> Command:
        frame = obs.frames[self.camera]
        if self.phase is AlignPhase.INIT:
            return self._init(obs, frame)
        track = self.model_tracker.update(frame)
        if track.status is TrackStatus.LOST:
            if self._lost_since is None:
                self._lost_since = obs.t
            if obs.t - self._lost_since > self.config.reinit_after_lost_s:
                self.reinitialisations += 1
                self._lost_since = None
                self.phase = AlignPhase.INIT
            return Command()  # hold still while the track is lost
        self._lost_since = None
        T_base_obj = frame.T_base_cam @ track.T_cam_obj
        self._update_velocity(obs.t, T_base_obj)
        self.T_base_obj = T_base_obj
        target = T_base_obj @ self.T_obj_ee_desired
        feed_forward = None
        if self.config.feed_forward:
            v, w = self._velocity[:3], self._velocity[3:]
            # the velocity of the desired gripper pose riding on the moving object
            feed_forward = np.concatenate([v + np.cross(w, target[:3, 3] - T_base_obj[:3, 3]), w])
        twist, self.pose_error = pbvs_twist(obs.T_base_ee, target, self.config.pbvs, feed_forward)
        return Command(arm_twist=twist, arm_frame=TwistFrame.EE)

    def _init(self, obs: Observation, frame) -> Command:
        detection = self.detector.detect(frame, self.target)
        if detection is None:
            return Command()
        T_cam_obj = self._start_model_track(frame, detection)
        if T_cam_obj is None:
            return Command()
        T_base_obj = frame.T_base_cam @ T_cam_obj
        if self.grasp is None:
            self.grasp = choose_grasp(self.grasps, T_base_obj, obs.T_base_ee)
            if self.grasp is None:
                return Command()
        self.T_base_obj = T_base_obj
        self._last = (obs.t, T_base_obj)
        self._velocity = np.zeros(6)
        self.phase = AlignPhase.TRACK
        return Command()

    def _update_velocity(self, t: float, T_base_obj: np.ndarray) -> None:
        if self._last is not None and t > self._last[0]:
            t0, T0 = self._last
            dt = t - t0
            v = (T_base_obj[:3, 3] - T0[:3, 3]) / dt
            w = so3_log(T_base_obj[:3, :3] @ T0[:3, :3].T) / dt
            a = 1.0 - math.exp(-dt / self.config.velocity_time_constant_s)
            self._velocity = (1 - a) * self._velocity + a * np.concatenate([v, w])
        self._last = (t, T_base_obj)

    def desired_ee(self, T_base_obj: np.ndarray) -> np.ndarray:
        """The desired gripper pose for an object pose (for judging against the truth)."""
        return T_base_obj @ self.T_obj_ee_desired


def pose_error_m_deg(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """Translation [m] and rotation [deg] between two poses."""
    d = invert(T_a) @ T_b
    return float(np.linalg.norm(T_b[:3, 3] - T_a[:3, 3])), math.degrees(
        float(np.linalg.norm(so3_log(d[:3, :3])))
    )
