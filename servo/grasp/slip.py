"""Slippage detection by vision [004 §6.2], [004 Figs. 17–19].

While the robot carries a grasped object, the model tracker gives T_cam_obj
and the arm's kinematics T_base_ee, hence the hand-object transform
T_hand_obj = T_base_ee^-1 T_base_cam T_cam_obj. A firm grasp keeps it
constant; a slip changes it. The monitor compares each estimate with the
one at the grasp, dT = T_hand_obj(grasp)^-1 T_hand_obj(now), and reports
a slip when the change exceeds a translation or a rotation threshold.

Tracker noise is filtered twice: the reference is the mean of the first
``reference_frames`` estimates after the grasp (not one noisy frame), and the
change is the component-wise median over the last ``median_frames``
estimates, so a single-frame outlier of the tracker is ignored while a real
slip, which persists, passes after about half the window. A slip must also
hold for ``persistence`` consecutive frames.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError
from servo.geometry.se3 import invert, so3_exp, so3_log
from servo.interfaces import SlipState


@dataclass(frozen=True)
class SlipMonitorConfig:
    """Thresholds [m], [rad] on the change of T_hand_obj, and the filter windows [frames]."""

    translation_m: float = 0.007
    rotation_rad: float = np.deg2rad(5.0)
    reference_frames: int = 5
    median_frames: int = 3
    persistence: int = 2

    def __post_init__(self) -> None:
        if not (self.translation_m > 0 and self.rotation_rad > 0):
            raise ConfigError(f"SlipMonitorConfig: thresholds must be > 0, got {self}")
        if min(self.reference_frames, self.median_frames, self.persistence) < 1:
            raise ConfigError(f"SlipMonitorConfig: windows must be >= 1 frame, got {self}")


def _check_pose(name: str, T) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ConfigError(f"{name} must be a finite (4, 4) pose, got shape {T.shape}")
    return T


class VisualSlipMonitor:
    """The SlipMonitor protocol of servo.interfaces on estimated hand-object poses."""

    def __init__(self, config: SlipMonitorConfig | None = None) -> None:
        self.config = config or SlipMonitorConfig()
        self._samples: list[np.ndarray] = []
        self._reference: np.ndarray | None = None
        self._recent: deque = deque(maxlen=self.config.median_frames)
        self._over = 0

    def start(self, T_hand_obj: np.ndarray) -> None:
        """Remember the grasp: T_hand_obj (4, 4) right after closing."""
        self._samples = [_check_pose("T_hand_obj", T_hand_obj)]
        self._reference = None
        self._recent.clear()
        self._over = 0

    def _reference_pose(self) -> np.ndarray:
        """The mean of the reference samples (rotation: mean in the tangent space of the first)."""
        T0 = self._samples[0]
        T = np.eye(4)
        T[:3, 3] = np.mean([s[:3, 3] for s in self._samples], axis=0)
        w = np.mean([so3_log(T0[:3, :3].T @ s[:3, :3]) for s in self._samples], axis=0)
        T[:3, :3] = T0[:3, :3] @ so3_exp(w)
        return T

    def update(self, T_hand_obj: np.ndarray) -> SlipState:
        """Compare the current estimate with the grasp's; slipping or not, and the change."""
        if not self._samples:
            raise ConfigError("VisualSlipMonitor.update before start")
        T = _check_pose("T_hand_obj", T_hand_obj)
        if self._reference is None:
            self._samples.append(T)
            if len(self._samples) >= self.config.reference_frames:
                self._reference = self._reference_pose()
            return SlipState(False, np.eye(4))
        dT = invert(self._reference) @ T
        self._recent.append(np.concatenate([dT[:3, 3], so3_log(dT[:3, :3])]))
        med = np.median(np.array(self._recent), axis=0)
        change = np.eye(4)
        change[:3, :3] = so3_exp(med[3:])
        change[:3, 3] = med[:3]
        over = (
            np.linalg.norm(med[:3]) > self.config.translation_m
            or np.linalg.norm(med[3:]) > self.config.rotation_rad
        )
        self._over = self._over + 1 if over else 0
        return SlipState(self._over >= self.config.persistence, change)
