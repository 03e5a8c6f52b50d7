"""How far a perception module's OK can be trusted: its reports against ground truth.

:class:`ModelTrackAudit` stands between a mission and its model tracker (the
``ModelTracker`` protocol passes through) and keeps the tracks it returned since the
last :meth:`ModelTrackAudit.judge`; the episode loop judges them against the simulator's
true pose at the same time. An OK track more than ``WRONG_M`` or ``WRONG_DEG`` from the
truth is *wrong* (the edges cannot tell a box's half-turn about its z axis, nor a
cylinder's spin, and the grasps do not mind either: both are taken off first).
"""

from __future__ import annotations

import math

import numpy as np

from servo.geometry.se3 import so3_log
from servo.interfaces import ModelTrack, TrackStatus
from servo.objects import object_model

WRONG_M, WRONG_DEG = 0.01, 5.0  # beyond either, an estimate reported OK is wrong
HALF_TURN_Z = np.diag([-1.0, -1.0, 1.0])


def symmetric_pose_error(T_est: np.ndarray, T_true: np.ndarray, label: str) -> tuple[float, float]:
    """(translation [m], rotation [deg]) of the estimate (4, 4) against the truth (4, 4):
    for a cylinder the angle between the axes, for a box the nearer of the pose and its
    half-turn about z."""
    et = float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))
    R_true, R_est = T_true[:3, :3], T_est[:3, :3]
    if object_model(label).shape == "cylinder":
        c = float(np.clip(R_est[:, 2] @ R_true[:, 2], -1.0, 1.0))
        return et, math.degrees(math.acos(c))
    angles = [np.linalg.norm(so3_log(R_true.T @ R_est @ S)) for S in (np.eye(3), HALF_TURN_Z)]
    return et, math.degrees(float(min(angles)))


class ModelTrackAudit:
    """A ModelTracker that keeps each track it returns for :meth:`judge`.

    Attributes:
        ok: tracks reported OK and judged so far.
        wrong: of those, the ones beyond WRONG_M or WRONG_DEG of the truth.
    """

    def __init__(self, tracker) -> None:
        self.tracker = tracker
        self.ok = self.wrong = 0
        self._pending: list[ModelTrack] = []

    def start(self, frame, label, T_cam_obj) -> ModelTrack:
        return self._keep(self.tracker.start(frame, label, T_cam_obj))

    def update(self, frame) -> ModelTrack:
        return self._keep(self.tracker.update(frame))

    def _keep(self, track: ModelTrack) -> ModelTrack:
        self._pending.append(track)
        return track

    def judge(self, T_cam_obj_true: np.ndarray, label: str) -> None:
        """Judge the tracks kept since the last call against the true pose T_cam_obj (4, 4)
        at the time of their frame, and forget them."""
        for track in self._pending:
            if track.status is not TrackStatus.OK:
                continue
            et, er = symmetric_pose_error(track.T_cam_obj, T_cam_obj_true, label)
            self.ok += 1
            self.wrong += et > WRONG_M or er > WRONG_DEG
        self._pending.clear()
