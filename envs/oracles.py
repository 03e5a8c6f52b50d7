"""Ground-truth implementations of the perception Protocols, optionally degraded.

For ablations ("how much does success drop when the tracker is vision instead
of oracle?") and robustness studies: each oracle reads the simulator's ground
truth and can add Gaussian noise, a constant bias, latency (in control steps)
and dropouts (a missed detection, a LOST track).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.se3 import invert, se3_exp, so3_log, transform_points
from servo.interfaces import (
    CameraFrame,
    Detection,
    HumanPose,
    ModelTrack,
    SlipState,
    Track2D,
    TrackStatus,
)
from servo.objects import object_model

MIN_DEPTH_M = 0.02  # an object with a point nearer than this is not seen [m]


@dataclass(frozen=True)
class Degradation:
    """How an oracle departs from the truth.

    Attributes:
        noise: standard deviation: [px] for image quantities; for poses the
            translation [m] (rotation uses ``rotation_noise`` [rad]).
        rotation_noise: [rad] standard deviation of pose rotation noise.
        bias: constant offset added: [px] (u and v) or [m] (x, y, z of the pose).
        latency: results are this many calls old.
        dropout: probability that a call returns nothing (None / LOST).
    """

    noise: float = 0.0
    rotation_noise: float = 0.0
    bias: float = 0.0
    latency: int = 0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        if min(self.noise, self.rotation_noise) < 0 or self.latency < 0:
            raise ConfigError(f"Degradation: noise and latency must be >= 0, got {self}")
        if not 0.0 <= self.dropout < 1.0:
            raise ConfigError(f"Degradation.dropout must be in [0, 1), got {self.dropout}")


class _Oracle:
    def __init__(
        self,
        sim: Simulation,
        camera: str,
        degradation: Degradation | None,
        rng: np.random.Generator | None,
    ) -> None:
        self.sim, self.camera = sim, camera
        self.degradation = degradation or Degradation()
        self.rng = rng or np.random.default_rng(0)
        self._history: deque = deque(maxlen=self.degradation.latency + 1)

    def _delayed(self, value):
        self._history.append(value)
        return self._history[0]

    def _dropped(self) -> bool:
        return self.degradation.dropout > 0 and self.rng.random() < self.degradation.dropout

    def _T_cam_obj(self, label: str) -> np.ndarray:
        return invert(self.sim.T_world_camera(self.camera)) @ self.sim.T_world_prop(label)

    def _noisy_pose(self, T: np.ndarray) -> np.ndarray:
        d = self.degradation
        if d.noise == 0 and d.rotation_noise == 0 and d.bias == 0:
            return T
        xi = np.concatenate(
            [self.rng.normal(0, d.noise, 3), self.rng.normal(0, d.rotation_noise, 3)]
        )
        T = T @ se3_exp(xi)
        T[:3, 3] += d.bias
        return T

    def _window(self, label: str) -> tuple[tuple[float, float, float, float], bool] | None:
        """Bounding box of the projected object (no occlusion); None when behind the camera."""
        cam = self.sim.camera_model(self.camera)
        T = self._T_cam_obj(label)
        uv, in_front = cam.project_masked(
            transform_points(T, object_model(label).outline_points(16)), near=MIN_DEPTH_M
        )
        if not np.all(in_front):
            return None
        lo, hi = uv.min(axis=0), uv.max(axis=0)
        centre_in = cam.in_image(((lo + hi) / 2)[None])[0]
        return (float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])), bool(
            centre_in
        )


class OracleDetector(_Oracle):
    """Finds the target when its projected centre is inside the image."""

    def __init__(self, sim, camera="hand", degradation=None, rng=None):
        super().__init__(sim, camera, degradation, rng)

    def detect(self, frame: CameraFrame, label: str) -> Detection | None:
        if label not in self.sim.prop_names:
            return None  # "I did not find the cup": it is not in the scene
        win = self._delayed(self._window(label))
        if win is None or not win[1] or self._dropped():
            return None
        (u0, v0, w, h), _ = win
        e = self.rng.normal(0, self.degradation.noise, 2) + self.degradation.bias
        return Detection(label, (u0 + e[0], v0 + e[1], w, h), 2.0)


class OracleWindowRefiner(_Oracle):
    """Tightens a window onto the object's true projected box (cut to the image), with
    the degradation's noise on its corner; None where the object is not in view."""

    def __init__(self, sim, camera="hand", degradation=None, rng=None):
        super().__init__(sim, camera, degradation, rng)

    def refine(self, frame: CameraFrame, detection: Detection) -> Detection | None:
        win = self._delayed(self._window(detection.label))
        if win is None or self._dropped():
            return None
        (u0, v0, w, h), _ = win
        e = self.rng.normal(0, self.degradation.noise, 2) + self.degradation.bias
        return Detection(detection.label, (u0 + e[0], v0 + e[1], w, h), detection.confidence)


class OracleTracker2D(_Oracle):
    """Tracks the projection of the object's centre; LOST when it leaves the image."""

    def __init__(self, sim, camera="hand", degradation=None, rng=None):
        super().__init__(sim, camera, degradation, rng)
        self.label: str | None = None
        self._last: np.ndarray | None = None

    def start(self, frame: CameraFrame, detection: Detection) -> Track2D:
        self.label = detection.label
        self._last = None
        return self.update(frame)

    def update(self, frame: CameraFrame) -> Track2D:
        win = self._delayed(self._window(self.label))
        if win is None or not win[1] or self._dropped():
            return Track2D(np.full(2, np.nan), np.zeros(2), (0, 0, 0, 0), TrackStatus.LOST)
        (u0, v0, w, h), _ = win
        cam = self.sim.camera_model(self.camera)
        p = cam.project(self._T_cam_obj(self.label)[:3, 3][None])[0]
        p = p + self.rng.normal(0, self.degradation.noise, 2) + self.degradation.bias
        vel = np.zeros(2) if self._last is None else p - self._last
        self._last = p
        return Track2D(p, vel, (u0, v0, w, h), TrackStatus.OK)


class OraclePoseInitializer(_Oracle):
    def __init__(self, sim, camera="hand", degradation=None, rng=None):
        super().__init__(sim, camera, degradation, rng)

    def initialize(self, frame: CameraFrame, detection: Detection) -> np.ndarray | None:
        if self._dropped():
            return None
        return self._noisy_pose(self._T_cam_obj(detection.label))


class OracleModelTracker(_Oracle):
    def __init__(self, sim, camera="hand", degradation=None, rng=None):
        super().__init__(sim, camera, degradation, rng)
        self.label: str | None = None

    def start(self, frame: CameraFrame, label: str, T_cam_obj: np.ndarray) -> ModelTrack:
        self.label = label
        return self.update(frame)

    def update(self, frame: CameraFrame) -> ModelTrack:
        T = self._delayed(self._T_cam_obj(self.label))
        d = self.degradation
        cov = np.diag([d.noise**2] * 3 + [d.rotation_noise**2] * 3)
        if self._dropped():
            return ModelTrack(T, cov, TrackStatus.LOST)
        return ModelTrack(self._noisy_pose(T), cov, TrackStatus.OK)


class OracleSlipMonitor(_Oracle):
    """Slip from the true hand-object transform: thresholds on its change since grasp."""

    def __init__(
        self,
        sim,
        label: str,
        translation: float = 0.01,
        rotation: float = 0.1,
        degradation=None,
        rng=None,
    ):
        super().__init__(sim, "hand", degradation, rng)
        self.label, self.translation, self.rotation = label, translation, rotation
        self._T0: np.ndarray | None = None

    def _T_hand_obj(self) -> np.ndarray:
        return invert(self.sim.T_world_tcp()) @ self.sim.T_world_prop(self.label)

    def start(self, T_hand_obj: np.ndarray | None = None) -> None:
        self._T0 = self._T_hand_obj()

    def update(self, T_hand_obj: np.ndarray | None = None) -> SlipState:
        dT = invert(self._T0) @ self._noisy_pose(self._delayed(self._T_hand_obj()))
        slipping = (
            np.linalg.norm(dT[:3, 3]) > self.translation
            or np.linalg.norm(so3_log(dT[:3, :3])) > self.rotation
        )
        return SlipState(bool(slipping), dT)


class OracleHumanTracker(_Oracle):
    """The HumanTracker protocol from the living room person's ground truth.

    Reports the person's 56 hinge angles [rad] and the positions [m, room frame] of
    envs.person.PERSON_JOINTS (the studio's joints and the right palm ``rpalm``),
    with the degradation's noise (per joint, [m]), bias, latency and dropouts (LOST);
    the frames are not looked at. ConfigError without a person in the scene.
    """

    def __init__(self, sim, degradation=None, rng=None):
        if sim.person is None:
            raise ConfigError("OracleHumanTracker: the scene has no person (SceneConfig.person)")
        super().__init__(sim, "room0", degradation, rng)

    def update(self, frames: dict) -> HumanPose:
        from envs.person import PERSON_JOINTS

        person = self.sim.person
        P, q = self._delayed((person.joint_positions(), person.hinge_angles()))
        d = self.degradation
        if self._dropped():
            return HumanPose(q, P, TrackStatus.LOST, PERSON_JOINTS)
        P = P + d.bias + self.rng.normal(0.0, d.noise, P.shape) if d.noise or d.bias else P
        return HumanPose(q, P, TrackStatus.OK, PERSON_JOINTS)
