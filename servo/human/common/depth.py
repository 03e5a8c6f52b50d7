"""3-D points of the person from depth views ([002]'s stereo input).

A :class:`DepthBackground` learns each pixel's depth of the empty scene
(mean and spread over a few frames); a pixel is the person's when it is
nearer than its background by more than ``k_sigma`` spreads and at least
``min_m``; a 3×3 opening then drops isolated pixels (the noise
outliers of the far background). The foreground pixels are back-projected with the calibration
into world points.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel


@dataclass(frozen=True)
class DepthBackgroundConfig:
    """k_sigma: spreads of the background depth a pixel must come nearer by; min_m: and at
    least this [m]; max_depth_m: farther measurements are ignored [m]."""

    k_sigma: float = 4.0
    min_m: float = 0.1
    max_depth_m: float = 8.0


class DepthBackground:
    """Per-pixel depth statistics of the empty scene from (n, H, W) depths [m]."""

    def __init__(self, empty_depths: np.ndarray, config: DepthBackgroundConfig | None = None):
        d = np.asarray(empty_depths, dtype=float)
        if d.ndim == 2:
            d = d[None]
        if d.ndim != 3 or d.shape[0] < 1:
            raise ConfigError(f"empty_depths must be (n, H, W) [m], got {d.shape}")
        self.config = config or DepthBackgroundConfig()
        finite = np.where(np.isfinite(d), d, np.nan)
        with warnings.catch_warnings():  # a pixel that never measures: inf below
            warnings.simplefilter("ignore", RuntimeWarning)
            self.mean = np.nanmean(finite, axis=0) if d.shape[0] else finite[0]
            self.std = np.nanstd(finite, axis=0) if d.shape[0] > 1 else np.zeros(d.shape[1:])
        self.mean = np.where(np.isfinite(self.mean), self.mean, np.inf)
        self.std = np.where(np.isfinite(self.std), self.std, 0.0)

    @property
    def shape(self) -> tuple[int, int]:
        return self.mean.shape

    def foreground(self, depth: np.ndarray) -> np.ndarray:
        """(H, W) bool: pixels nearer than the empty scene (see the module docstring)."""
        z = np.asarray(depth, dtype=float)
        if z.shape != self.shape:
            raise ConfigError(f"depth must be {self.shape} like the background, got {z.shape}")
        c = self.config
        margin = np.maximum(c.min_m, c.k_sigma * self.std)
        with np.errstate(invalid="ignore"):
            fg = np.isfinite(z) & (z < c.max_depth_m) & (z < self.mean - margin)
        # isolated pixels are the far background's noise outliers: an opening removes them
        kernel = np.ones((3, 3), np.uint8)
        return cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN, kernel).astype(bool)


def depth_points(
    depth: np.ndarray, mask: np.ndarray, camera: CameraModel, T_world_cam: np.ndarray
) -> np.ndarray:
    """(N, 3) world points [m] of the ``mask`` pixels of a depth image (H, W) [m]."""
    z = np.asarray(depth, dtype=float)
    if z.shape != (camera.height, camera.width) or mask.shape != z.shape:
        raise ConfigError(
            f"depth and mask must be {(camera.height, camera.width)}, got {z.shape}, {mask.shape}"
        )
    v, u = np.nonzero(mask)
    P_cam = camera.back_project(np.column_stack([u, v]).astype(float), z[v, u])
    T = np.asarray(T_world_cam, dtype=float)
    return P_cam @ T[:3, :3].T + T[:3, 3]


def person_points(frames: dict, backgrounds: dict[str, DepthBackground]) -> np.ndarray:
    """(M, 3) world points [m] of the person in every frame with depth (CameraFrame.depth;
    colour-only frames are ignored), each view against its background ``backgrounds[name]``,
    the views in name order."""
    views = {n: f for n, f in frames.items() if f.depth is not None}
    if not views:
        raise ConfigError("person_points needs frames with depth")
    missing = [n for n in views if n not in backgrounds]
    if missing:
        raise ConfigError(f"no depth background for views {missing}")
    return np.concatenate([
        depth_points(f.depth, backgrounds[n].foreground(f.depth), f.camera, f.T_base_cam)
        for n, f in sorted(views.items())
    ])  # fmt: skip
