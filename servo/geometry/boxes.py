"""Oriented boxes as known occluders, and which lines of sight they block.

A robot knows where its own body is (kinematics, calibration, its links'
geometry); a model tracker looking past its gripper should not match model
edges that the gripper hides. Boxes are cheap and exact to test: the segment
from the camera centre to a point is clipped against the box's three slabs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError


@dataclass(frozen=True)
class OrientedBox:
    """A box: pose T_frame_box (4, 4) of its centre and axes, half extents (3,) [m]."""

    T_frame_box: np.ndarray
    half_size_m: np.ndarray

    def __post_init__(self) -> None:
        T = np.asarray(self.T_frame_box, dtype=float)
        h = np.asarray(self.half_size_m, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ConfigError(f"OrientedBox.T_frame_box must be a finite (4, 4) pose, got {T}")
        if h.shape != (3,) or not np.all(h > 0):
            raise ConfigError(f"OrientedBox.half_size_m must be 3 positive extents, got {h}")
        object.__setattr__(self, "T_frame_box", T)
        object.__setattr__(self, "half_size_m", h)

    def moved(self, T_new_frame: np.ndarray) -> OrientedBox:
        """The same box expressed in another frame: T_new_frame (4, 4) @ T_frame_box."""
        T = np.asarray(T_new_frame, dtype=float)
        return OrientedBox(T @ self.T_frame_box, self.half_size_m)


def segments_blocked(points_cam: np.ndarray, boxes: tuple[OrientedBox, ...] | list) -> np.ndarray:
    """(N,) bool: whether the segment from the camera centre (origin) to each point
    (N, 3) [m, camera frame] passes through any box (boxes in the camera frame).

    A point inside a box is blocked; a box wholly behind the point is not; a box that
    holds the camera centre is the camera's own housing, which it looks out of: it
    blocks nothing.
    """
    P = np.asarray(points_cam, dtype=float).reshape(-1, 3)
    blocked = np.zeros(len(P), dtype=bool)
    for box in boxes:
        R, c = box.T_frame_box[:3, :3], box.T_frame_box[:3, 3]
        o = R.T @ (-c)  # the camera centre in box coordinates (3,)
        if np.all(np.abs(o) <= box.half_size_m):
            continue  # the camera's housing
        d = P @ R  # the segment directions in box coordinates: R^T p (N, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / d
            t1 = (-box.half_size_m - o) * inv
            t2 = (box.half_size_m - o) * inv
        lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
        # a direction parallel to a slab: inside it for all t, or never
        parallel = d == 0
        inside = np.abs(o) <= box.half_size_m
        lo = np.where(parallel, np.where(inside, -np.inf, np.inf), lo)
        hi = np.where(parallel, np.where(inside, np.inf, -np.inf), hi)
        t_enter, t_exit = lo.max(axis=1), hi.min(axis=1)
        blocked |= (t_enter <= t_exit) & (t_exit >= 0.0) & (t_enter <= 1.0)
    return blocked
