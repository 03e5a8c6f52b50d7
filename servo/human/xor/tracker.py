"""A multi-view human tracker by silhouette XOR fitting ([001 §4], [001 §6]).

Per frame: silhouettes by background subtraction in every view (one
BackgroundModel per camera), then the body model's pose fitted to them
(servo.human.xor.xor_fit) from a prediction: the previous pose moved on by
``prediction`` times the last frame's change of the root position and the
joint angles (a damped constant velocity; at 20 fps a walking leg moves
several centimetres a frame). Implements the HumanTracker
protocol of servo.interfaces: joint angles (the model's hinges) and 3-D
joint positions out, with a status — LOST when the fitted silhouettes
still disagree with the input on more than ``lost_share`` of it.

With ``motion_field`` set, the fitted pose is then corrected by the motion
field of [001 §9] (servo.human.xor.motion_field): the model textured with
the previous frame's images is rendered at the fitted pose, its optical
flow to this frame's segmented images gives 3-D goals for the model's
vertices, and the pose follows them level by level (the predictor-corrector
scheme of [001 §3]).
"""

from __future__ import annotations

import numpy as np

from servo.errors import ConfigError
from servo.human.common.body import BodyModel
from servo.human.common.silhouette import BackgroundModel
from servo.human.xor.motion_field import CorrectiveMotionField, MotionFieldConfig
from servo.human.xor.xor_fit import XorFitConfig, XorFitter
from servo.interfaces import CameraFrame, HumanPose, TrackStatus


class SilhouetteXorTracker:
    """HumanTracker: background subtraction + hierarchical XOR fitting.

    Args:
        model: the person's body model (geometry and kinematics).
        backgrounds: camera name -> BackgroundModel of that camera's empty scene.
        q_start: the initial pose (nq,) ([001]: the actor starts in a known pose).
        config: fitting budget.
        lost_share: XOR pixels over input silhouette pixels beyond which a frame is LOST.
        prediction: factor on the last frame's change for the next start (0: none).
        motion_field: parameters of the corrective motion field step; None: silhouettes only.
    """

    def __init__(
        self,
        model: BodyModel,
        backgrounds: dict[str, BackgroundModel],
        q_start: np.ndarray,
        config: XorFitConfig | None = None,
        lost_share: float = 0.8,
        prediction: float = 0.8,
        motion_field: MotionFieldConfig | None = None,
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
        self.motion_field_config = motion_field
        self._corrector: CorrectiveMotionField | None = None
        self._images_prev: list[np.ndarray] | None = None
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
            self._corrector = (
                CorrectiveMotionField(self.model, cams, poses, self.motion_field_config)
                if self.motion_field_config is not None
                else None
            )
            self._images_prev = None
        return self._fitter

    def update(self, frames: dict[str, CameraFrame]) -> HumanPose:
        """Estimate the pose from synchronised calibrated views."""
        self.prepare(frames)
        self.silhouettes = [self.backgrounds[n].segment(frames[n].image) for n in self._names]
        return self.update_silhouettes(self.silhouettes, [frames[n].image for n in self._names])

    def update_silhouettes(
        self, silhouettes: list[np.ndarray], images: list[np.ndarray] | None = None
    ) -> HumanPose:
        """The same from given silhouettes (in the order of the cameras' sorted names) and, for
        the motion-field step, the images they came from (same order)."""
        if self._fitter is None:
            raise ConfigError("update_silhouettes needs prepare(frames) or update(frames) first")
        start = self.q.copy()
        moved = self.q - self.q_prev
        start[:3] += self.prediction * moved[:3]  # root position
        start[7:] += self.prediction * moved[7:]  # hinge angles
        q, stats = self._fitter.fit(start, silhouettes)
        area = max(1, sum(int(np.count_nonzero(s)) for s in silhouettes))
        stats["xor_share"] = stats["xor"] / area
        status = TrackStatus.OK if stats["xor_share"] <= self.lost_share else TrackStatus.LOST
        stats["q_silhouette"] = q
        if status is TrackStatus.OK and self._corrector is not None:
            if images is None:
                raise ConfigError("the motion-field step needs the images: update(frames)")
            if self._images_prev is not None:
                q, stats["motion_field"] = self._corrector.correct(
                    q, self.q, self._images_prev, images, silhouettes
                )
            self._images_prev = [np.asarray(im) for im in images]
        self.last_stats = stats
        if status is TrackStatus.OK:
            self.q_prev, self.q = self.q, q
        joints = self._fitter.joint_positions(self.q)
        return HumanPose(self.q[7:].copy(), joints, status, self._fitter.joint_names)
