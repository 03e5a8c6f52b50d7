"""A multi-view human tracker by silhouette XOR fitting (paper 001 §4, §6).

Per frame: silhouettes by background subtraction in every view (one
BackgroundModel per camera), then the body model's pose fitted to them
(servo.human.xor_fit) from a prediction: the previous pose moved on by
``prediction`` times the last frame's change of the root position and the
joint angles (a damped constant velocity; at 20 fps a walking leg moves
several centimetres a frame — measured on the walk clip, the prediction
halves the mean joint error, 47 -> 26 mm). Implements the HumanTracker
protocol of servo.interfaces: joint angles (the model's hinges) and 3-D
joint positions out, with a status — LOST when the fitted silhouettes
still disagree with the input on more than ``lost_share`` of it.
"""

from __future__ import annotations

import numpy as np

from servo.errors import ConfigError
from servo.human.body import BodyModel
from servo.human.silhouette import BackgroundModel
from servo.human.xor_fit import XorFitConfig, XorFitter
from servo.interfaces import CameraFrame, HumanPose, TrackStatus


class SilhouetteXorTracker:
    """HumanTracker: background subtraction + hierarchical XOR fitting.

    Args:
        model: the person's body model (geometry and kinematics).
        backgrounds: camera name -> BackgroundModel of that camera's empty scene.
        q_start: the initial pose (nq,) (paper 001: the actor starts in a known pose).
        config: fitting budget.
        lost_share: XOR pixels over input silhouette pixels beyond which a frame is LOST.
        prediction: factor on the last frame's change for the next start (0: none).
    """

    def __init__(
        self,
        model: BodyModel,
        backgrounds: dict[str, BackgroundModel],
        q_start: np.ndarray,
        config: XorFitConfig | None = None,
        lost_share: float = 0.8,
        prediction: float = 0.8,
    ) -> None:
        q = np.asarray(q_start, dtype=float)
        if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
            raise ConfigError(f"q_start must be finite ({model.nq},), got {q.shape}")
        if not backgrounds:
            raise ConfigError("SilhouetteXorTracker needs a background model per camera")
        self.model, self.backgrounds, self.q = model, dict(backgrounds), q
        if not 0.0 <= prediction <= 1.0:
            raise ConfigError(f"prediction must be in [0, 1], got {prediction}")
        self.config, self.lost_share, self.prediction = (
            config or XorFitConfig(),
            lost_share,
            prediction,
        )
        self.q_prev = q.copy()
        self._fitter: XorFitter | None = None
        self._names: tuple[str, ...] = ()
        self.last_stats: dict = {}
        self.silhouettes: list[np.ndarray] = []

    def prepare(self, frames: dict[str, CameraFrame]) -> XorFitter:
        """The fitter for these frames' calibrated cameras (built on first use)."""
        names = tuple(sorted(frames))
        missing = [n for n in names if n not in self.backgrounds]
        if missing:
            raise ConfigError(f"no background model for cameras {missing}")
        if self._fitter is None or names != self._names:
            cams = [frames[n].camera for n in names]
            poses = [frames[n].T_base_cam for n in names]  # world frame in the studio
            self._fitter, self._names = XorFitter(self.model, cams, poses, self.config), names
        return self._fitter

    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Estimate the pose from synchronised calibrated views."""
        self.prepare(frames)
        self.silhouettes = [self.backgrounds[n].segment(frames[n].image) for n in self._names]
        return self.update_silhouettes(self.silhouettes)

    def update_silhouettes(self, silhouettes: list[np.ndarray]) -> HumanPose:
        """The same from given silhouettes (in the order of the cameras' sorted names)."""
        if self._fitter is None:
            raise ConfigError("update_silhouettes needs prepare(frames) or update(frames) first")
        start = self.q.copy()
        moved = self.q - self.q_prev
        start[:3] += self.prediction * moved[:3]  # root position
        start[7:] += self.prediction * moved[7:]  # hinge angles
        q, stats = self._fitter.fit(start, silhouettes)
        area = max(1, sum(int(np.count_nonzero(s)) for s in silhouettes))
        stats["xor_share"] = stats["xor"] / area
        self.last_stats = stats
        status = TrackStatus.OK if stats["xor_share"] <= self.lost_share else TrackStatus.LOST
        if status is TrackStatus.OK:
            self.q_prev, self.q = self.q, q
        return HumanPose(self.q[7:].copy(), self._fitter.joint_positions(self.q), status)
