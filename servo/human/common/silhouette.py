"""Silhouettes by background subtraction [001 §4].

Per-pixel colour statistics of the empty scene: the mean and standard
deviation of each channel over a few background frames. A pixel is
foreground when it departs from its background by more than ``k_sigma``
standard deviations (and ``min_difference`` grey levels) in some channel.
Shadows darken the background without changing its colour: a pixel whose
colour vector points within ``shadow_angle_deg`` of the background's (the
angle between the two RGB vectors, a hue-and-saturation angle that ignores
brightness) and whose brightness is between ``shadow_brightness`` of the
background's is a shadow, hence background. A small closing and opening
(OpenCV) clean the mask, and blobs smaller than ``min_blob_px`` go; with
``largest_only`` only the largest blob stays (one person in view: flickering
lights and passers-by at the border are not them).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError


@dataclass(frozen=True)
class BackgroundConfig:
    """Thresholds of the background subtraction (see the module docstring)."""

    k_sigma: float = 4.0
    min_sigma: float = 2.0  # [grey levels] floor of the per-pixel deviation
    min_difference: float = 18.0  # [grey levels]
    shadow_angle_deg: float = 3.0
    shadow_brightness: tuple[float, float] = (0.45, 0.97)
    morphology_px: int = 3
    min_blob_px: int = 30
    largest_only: bool = False

    def __post_init__(self) -> None:
        lo, hi = self.shadow_brightness
        if not (self.k_sigma > 0 and self.min_sigma > 0 and 0 < lo < hi <= 1.0):
            raise ConfigError(f"BackgroundConfig: thresholds out of range, got {self}")
        if self.morphology_px < 0 or self.min_blob_px < 0:
            raise ConfigError(f"BackgroundConfig: sizes must be >= 0, got {self}")


def _as_images(frames, name: str) -> np.ndarray:
    a = np.asarray(frames)
    if a.ndim == 3:
        a = a[None]
    if a.ndim != 4 or a.shape[-1] != 3 or a.dtype != np.uint8:
        raise ConfigError(
            f"{name} must be (H, W, 3) or (N, H, W, 3) uint8 RGB, got {a.shape} {a.dtype}"
        )
    return a


class BackgroundModel:
    """Per-pixel background statistics of one camera; ``segment`` cuts out the foreground."""

    def __init__(self, background_frames, config: BackgroundConfig | None = None) -> None:
        b = _as_images(background_frames, "background_frames").astype(np.float32)
        self.config = c = config or BackgroundConfig()
        self.mean = b.mean(axis=0)  # (H, W, 3)
        self.sigma = np.maximum(b.std(axis=0), c.min_sigma)
        self._mean_norm = np.linalg.norm(self.mean, axis=2) + 1e-6
        self._cos_shadow = np.cos(np.radians(c.shadow_angle_deg))

    @property
    def shape(self) -> tuple[int, int]:
        return self.mean.shape[:2]

    def classify(self, image) -> tuple[np.ndarray, np.ndarray]:
        """(foreground, shadow) (H, W) bool masks of ``image`` before the clean-up."""
        img = _as_images(image, "image")[0]
        if img.shape[:2] != self.shape:
            raise ConfigError(
                f"image must be {self.shape} like the background, got {img.shape[:2]}"
            )
        c = self.config
        x = img.astype(np.float32)
        diff = np.abs(x - self.mean)
        changed = np.any((diff > c.k_sigma * self.sigma) & (diff > c.min_difference), axis=2)
        norm = np.linalg.norm(x, axis=2) + 1e-6
        cos = np.einsum("hwc,hwc->hw", x, self.mean) / (norm * self._mean_norm)
        ratio = norm / self._mean_norm
        lo, hi = c.shadow_brightness
        shadow = changed & (cos >= self._cos_shadow) & (ratio >= lo) & (ratio <= hi)
        return changed & ~shadow, shadow

    def segment(self, image) -> np.ndarray:
        """(H, W) bool silhouette of ``image`` (H, W, 3) uint8 RGB."""
        fg, _ = self.classify(image)
        c = self.config
        mask = fg.astype(np.uint8)
        if c.morphology_px > 0:
            k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (c.morphology_px,) * 2)
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k)
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, k)
        if c.min_blob_px > 0 or c.largest_only:
            n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
            area = stats[1:, cv2.CC_STAT_AREA]
            keep = area >= c.min_blob_px
            if c.largest_only and len(area):
                keep &= np.arange(len(area)) == np.argmax(area)
            mask = np.concatenate([[0], keep.astype(np.uint8)])[labels].astype(np.uint8)
        return mask.astype(bool)
