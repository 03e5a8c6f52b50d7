"""The correlation filter's features: gradient-orientation histograms per cell with the
grey level and the chromaticity (:func:`patch_features`)."""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

CELL_PX = 4  # feature cell [patch px]
ORIENTATIONS = 9  # unsigned gradient-orientation bins over [0, pi)
HOG_WEIGHT, GREY_WEIGHT, CHROMA_WEIGHT = 0.5, 1.0, 3.0  # the channels' scales


_UNSIGNED = np.r_[np.arange(ORIENTATIONS), np.arange(ORIENTATIONS), 0].astype(np.int32)


@lru_cache(maxsize=64)
def _half_cells(h: int, w: int) -> np.ndarray:
    """(h, w) int32: each pixel's half-cell index x ORIENTATIONS, for an (h, w) patch."""
    half, cols = CELL_PX // 2, w // CELL_PX
    cell = (np.arange(h)[:, None] // half) * (2 * cols) + (np.arange(w)[None, :] // half)
    return (cell * ORIENTATIONS).astype(np.int32)


def patch_features(patch_gray: np.ndarray, patch_rgb: np.ndarray) -> np.ndarray:
    """(rows, cols, ORIENTATIONS + 3) float32 cell features of a patch whose sides are
    multiples of CELL_PX: normalised orientation histogram, grey level and chromaticity.

    patch_gray: (h, w) float32 [0, 255]; patch_rgb: (h, w, 3) uint8."""
    h, w = patch_gray.shape
    rows, cols = h // CELL_PX, w // CELL_PX
    cell = _half_cells(h, w)
    gu = cv2.Sobel(patch_gray, cv2.CV_32F, 1, 0, ksize=1)
    gv = cv2.Sobel(patch_gray, cv2.CV_32F, 0, 1, ksize=1)
    magnitude, angle = cv2.cartToPolar(gu, gv)
    # unsigned orientations: theta and theta + pi in one bin (a table of the 2 x 9 signed
    # bins, and a last entry for an angle of 2 pi exactly)
    bins = _UNSIGNED[(angle * np.float32(ORIENTATIONS / np.pi)).astype(np.int32)]
    # the magnitude into its orientation bin, summed per half cell (one bincount), then
    # each cell the [1 3 3 1] / 8 tent over the four half cells about it in each axis:
    # spatially interpolated bins, the features move smoothly with the patch
    fine = np.bincount((cell + bins).ravel(), weights=magnitude.ravel(),
                       minlength=4 * rows * cols * ORIENTATIONS)  # fmt: skip
    p = np.zeros((2 * rows + 2, 2 * cols + 2, ORIENTATIONS), np.float32)
    p[1:-1, 1:-1] = fine.reshape(2 * rows, 2 * cols, ORIENTATIONS)  # no half cells outside
    p = p[0:-3:2] + 3.0 * (p[1:-2:2] + p[2:-1:2]) + p[3::2]
    hist = (p[:, 0:-3:2] + 3.0 * (p[:, 1:-2:2] + p[:, 2:-1:2]) + p[:, 3::2]) * (1.0 / 64.0)
    out = np.empty((rows, cols, ORIENTATIONS + 3), np.float32)
    energy = cv2.boxFilter(hist.sum(axis=2), -1, (3, 3), normalize=True)
    scale = HOG_WEIGHT / (energy + 0.1 * float(energy.mean()) + 1e-3)
    np.multiply(hist, scale[..., None], out=out[..., :ORIENTATIONS])
    small = cv2.resize(patch_rgb, (cols, rows), interpolation=cv2.INTER_AREA).astype(np.float32)
    total = small.sum(axis=2)
    grey = total / 3.0
    out[..., ORIENTATIONS] = (GREY_WEIGHT / 255.0) * (grey - grey.mean())
    chroma = small[..., :2] / (total + 1.0)[..., None]
    out[..., ORIENTATIONS + 1 :] = CHROMA_WEIGHT * (chroma - chroma.mean((0, 1)))
    return out
