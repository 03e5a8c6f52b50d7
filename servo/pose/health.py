"""Track health: the figures that accept or refuse a frame's edge measurement, and the
runs of frames after which a track is lost for good [004 §5] [004 Fig. 10].

A measurement is refused (the frame is LOST) with too few nodes, too small a share of
them matched (occlusion, a wrong pose), a large robust residual, a large projection
error, or a pose inconsistent with the motion model (the filter's innovation gate).
A started track is OK only once confirmed: from its first accepted frame whose projection
error is low (``confirm_projection_error_deg``), and again so after every refused frame.
After ``max_coast_frames`` refused or unconfirmed frames, or after a run of
``drift_frames`` accepted frames whose edges match but whose projection error stays
high (locked onto another outline), the track stays LOST and the caller re-initialises.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from servo.pose.estimator import PoseFit
from servo.pose.moving_edges import gradient_angles
from servo.pose.nodes import Nodes
from servo.pose.tracker_config import EdgeTrackerConfig


class Measurement(NamedTuple):
    """One frame's edge measurement: the fitted pose, its nodes and the health figures."""

    T_cam_obj: np.ndarray
    fit: PoseFit | None
    nodes: Nodes
    found: np.ndarray  # (N,) edge found along the normal
    match_share: float  # share of nodes found with weight > 0.5
    ok: bool
    contrast: np.ndarray | None = None  # (N, C) of the edges found (moving_edges.EdgeMatches)
    projection_error_deg: float = float("nan")  # see EdgeTrackerConfig.max_projection_error_deg


def matched_nodes(found: np.ndarray, fit: PoseFit) -> np.ndarray:
    """(N,) bool: the nodes whose edge was found (found (N,)) and fitted with robust weight
    > 0.5 (fit.weights, one per found node)."""
    matched = np.zeros(len(found), dtype=bool)
    matched[np.flatnonzero(found)] = fit.weights > 0.5
    return matched


def projection_error_deg(intensities: np.ndarray, nodes: Nodes, threshold: float) -> float:
    """Mean angle [deg] between the nodes' normals and the image gradient under them, over
    the nodes on a gradient stronger than ``threshold`` [levels/px] (90 with fewer than 6).

    Args:
        intensities: (H, W, C) float32 (:func:`servo.pose.moving_edges.search_image`).
        nodes: the model's nodes projected at the pose to judge.
    """
    angles, strong = gradient_angles(intensities, nodes.pixels, nodes.normals, threshold)
    return float(angles[strong].mean()) if strong.sum() >= 6 else 90.0


def acceptable(
    config: EdgeTrackerConfig, share: float, fit: PoseFit, error_deg: float, T: np.ndarray
) -> bool:
    """Whether a fitted pose T (4, 4) passes the health figures: matched share, robust
    residual scale [px], projection error [deg], in front of the camera, finite."""
    c = config
    return bool(
        share >= c.min_match_share
        and fit.scale <= c.max_residual_px
        and error_deg <= c.max_projection_error_deg
        and T[2, 3] > 0.05
        and np.all(np.isfinite(T))
    )


class TrackHealth:
    """The runs of failed and of drifting frames of one track (reset by start()).

    Attributes:
        failed_frames: consecutive frames without an accepted (and confirmed) measurement.
        drift_frames: consecutive accepted frames above the drift projection error.
        confirmed: an accepted frame since start() had a low projection error.
    """

    def __init__(self, config: EdgeTrackerConfig) -> None:
        self.config = config
        self.failed_frames = 0
        self.drift_frames = 0
        self.confirmed = config.confirm_projection_error_deg is None

    def reset(self) -> None:
        self.failed_frames = self.drift_frames = 0
        self.confirmed = self.config.confirm_projection_error_deg is None

    def confirm(self, ok: bool, projection_error_deg: float) -> bool:
        """Whether an accepted frame (ok) may report OK: once the track is confirmed,
        by this frame or an earlier one since start()."""
        limit = self.config.confirm_projection_error_deg
        if ok and not self.confirmed and projection_error_deg <= limit:
            self.confirmed = True
        return ok and self.confirmed

    def in_ok_band(self, match_share: float, projection_error_deg: float) -> bool:
        """Whether a confirmed frame's figures lie in the band that may report OK
        (EdgeTrackerConfig.ok_projection_error_deg, ok_match_share)."""
        c = self.config
        return (
            c.ok_projection_error_deg is None or projection_error_deg <= c.ok_projection_error_deg
        ) and (c.ok_match_share is None or match_share >= c.ok_match_share)

    @property
    def given_up(self) -> bool:
        """More than max_coast_frames failed frames in a row: LOST until start()."""
        return self.failed_frames > self.config.max_coast_frames

    def drifted(self, ok: bool, projection_error_deg: float) -> bool:
        """Count a frame (ok: its measurement accepted so far, with this projection error
        [deg]); True when it ends a run of drift_frames drifting frames, after which the
        track gives up (the frame is then to be refused)."""
        c = self.config
        if ok and projection_error_deg > c.drift_projection_error_deg:
            self.drift_frames += 1
            if self.drift_frames >= c.drift_frames:  # locked onto another outline
                self.failed_frames = c.max_coast_frames
                return True
        else:
            self.drift_frames = 0
        return False

    def record(self, ok: bool) -> None:
        """The frame's outcome: an accepted (and confirmed) frame ends the run of failed
        ones; a failed one leaves the track to be confirmed again."""
        self.failed_frames = 0 if ok else self.failed_frames + 1
        if not ok and self.config.confirm_projection_error_deg is not None:
            self.confirmed = False
