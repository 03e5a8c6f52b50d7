"""Dense cell features of an image and their scale pyramid (for view-based recognition).

Each cell of ``cell_px`` x ``cell_px`` pixels gets ``N_CHANNELS`` values:

* 9 bins of unsigned gradient orientation (0-180°), each the mean gradient
  magnitude of the cell's pixels in that bin (the strongest colour channel
  per pixel, as in HOG), divided by the root mean energy of the 3 x 3 cells
  around it and clipped at 0.5: the shape, invariant to contrast;
* 11 colour names: the share of the cell's pixels in each of 8 hue
  sectors (saturation >= 0.25) or, for unsaturated pixels, dark, grey or
  white (value < 0.3, < 0.75, above): the colour layout, hue invariant to
  the light's intensity;
* the cell's mean chromaticity r and g (R, G over R + G + B, minus 1/3,
  times 3);
* log(1 + mean gradient magnitude) / 4: how textured the cell is (the only
  contrast-dependent value; it keeps flat wall from looking like print).

A linear classifier over a window of cells is then a correlation of its
weights with these maps (detector.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError

N_ORIENTATIONS = 9
N_HUES = 8
N_COLOURS = N_HUES + 3
N_CHANNELS = N_ORIENTATIONS + N_COLOURS + 3
_RGB = N_ORIENTATIONS + N_COLOURS  # first of the R, G, B maps (pixel maps only)
_EPS_ENERGY = 4.0**2  # [grey level / px]^2: flat regions are not normalised up to noise
_CLIP = 0.5


def _pixel_maps(image: np.ndarray) -> np.ndarray:
    """(N_CHANNELS + 1) / 4 groups of 4 per-pixel maps, (G, H, W, 4) float32 (the
    most channels OpenCV's area resampling takes at a time): magnitude per
    orientation bin, one-hot colour name, R, G, B (the chromaticity is formed
    after pooling), and the total magnitude; channel k is group k // 4, slot k % 4."""
    f = image.astype(np.float32)
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=1)
    mag2 = gx * gx + gy * gy
    # the strongest colour channel per pixel (the first of equals)
    second = mag2[..., 1] > mag2[..., 0]
    third = mag2[..., 2] > np.maximum(mag2[..., 0], mag2[..., 1])

    def strongest(a: np.ndarray) -> np.ndarray:
        return np.where(third, a[..., 2], np.where(second, a[..., 1], a[..., 0]))

    gx, gy, mag = strongest(gx), strongest(gy), np.sqrt(strongest(mag2))
    angle = np.arctan2(gy, gx) % np.pi  # unsigned orientation
    b = np.minimum((angle * (N_ORIENTATIONS / np.pi)).astype(np.intp), N_ORIENTATIONS - 1)
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)  # H in [0, 180), S and V in [0, 255]
    hue = hsv[..., 0].astype(np.intp) * N_HUES // 180
    grey = np.where(hsv[..., 2] < 77, N_HUES, np.where(hsv[..., 2] < 191, N_HUES + 1, N_HUES + 2))
    name = np.where(hsv[..., 1] >= 64, hue, grey)
    h, w = mag.shape
    groups = np.zeros(((N_CHANNELS + 1) // 4, h, w, 4), np.float32)
    flat = groups.reshape(-1)
    pixel = 4 * np.arange(h * w).reshape(h, w)

    def at(channel: np.ndarray) -> np.ndarray:  # flat index of (channel, pixel)
        return (channel >> 2) * (4 * h * w) + pixel + (channel & 3)

    flat[at(b)] = mag
    flat[at(N_ORIENTATIONS + name)] = 1.0
    rgb = groups[_RGB // 4]  # _RGB is a multiple of 4: R, G, B, magnitude
    rgb[..., :3] = f
    rgb[..., 3] = mag
    return groups


def _area_resize(groups: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Area-weighted resampling of grouped maps (G, H, W, 4) to (G, size[1], size[0], 4)."""
    out = np.empty((groups.shape[0], size[1], size[0], 4), np.float32)
    for g, group in enumerate(groups):
        out[g] = cv2.resize(group, size, interpolation=cv2.INTER_AREA)
    return out


def _sum_cells(groups: np.ndarray, cell_px: float) -> np.ndarray:
    """Mean of grouped maps over cells of ``cell_px`` (G, H // cell_px, W // cell_px, 4)."""
    hc, wc = int(groups.shape[1] / cell_px), int(groups.shape[2] / cell_px)
    if hc < 1 or wc < 1:
        raise ConfigError(f"cell features: image {groups.shape[1:3]} is smaller than one cell")
    h, w = int(round(hc * cell_px)), int(round(wc * cell_px))
    if (h, w) != groups.shape[1:3]:
        groups = np.ascontiguousarray(groups[:, :h, :w])
    return _area_resize(groups, (wc, hc))


def _normalise(groups: np.ndarray, border: int = 0) -> np.ndarray:
    """Cell features (Hc + 2 border, Wc + 2 border, N_CHANNELS) from pooled grouped
    pixel maps (G, Hc, Wc, 4), with ``border`` cells of zeros on every side."""
    hc, wc = groups.shape[1:3]
    padded = np.zeros((hc + 2 * border, wc + 2 * border, N_CHANNELS), np.float32)
    out = padded[border : border + hc, border : border + wc]
    # channel k of the pooled maps is groups[k // 4][..., k % 4]: copy the
    # orientation and colour channels in place, then normalise the orientations
    for g in range(_RGB // 4):
        out[..., 4 * g : 4 * g + 4] = groups[g]
    hist = out[..., :N_ORIENTATIONS]
    energy = cv2.boxFilter(np.square(hist).sum(axis=2), -1, (3, 3), borderType=cv2.BORDER_REFLECT)
    np.divide(hist, np.sqrt(energy + _EPS_ENERGY)[..., None], out=hist)
    np.minimum(hist, _CLIP, out=hist)
    rgb = groups[_RGB // 4]  # R, G, B, magnitude
    total = rgb[..., :3].sum(axis=2) + 1.0
    out[..., _RGB] = 3.0 * (rgb[..., 0] / total - 1.0 / 3.0)
    out[..., _RGB + 1] = 3.0 * (rgb[..., 1] / total - 1.0 / 3.0)
    out[..., _RGB + 2] = np.log1p(rgb[..., 3]) / 4.0
    return padded


def _pool(maps: np.ndarray, cell_px: float) -> np.ndarray:
    return _normalise(_sum_cells(maps, cell_px))


def _check_image(image) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ConfigError(
            f"recognition: image must be (H, W, 3) uint8 RGB, got {img.shape} {img.dtype}"
        )
    return img


def cell_features(image: np.ndarray, cell_px: float = 4.0) -> np.ndarray:
    """(H // cell_px, W // cell_px, N_CHANNELS) float32 features of an RGB image.

    image: (H, W, 3) uint8 RGB; cell_px >= 1 may be fractional (area-weighted pooling).
    """
    return _pool(_pixel_maps(_check_image(image)), cell_px)


@dataclass(frozen=True)
class PyramidLevel:
    """Features (Hc, Wc, C) with cells of ``cell_px`` image pixels (scale = 4 / cell_px)."""

    cell_px: float
    features: np.ndarray


def feature_pyramid(
    image: np.ndarray,
    cell_sizes_px: np.ndarray,
    min_cells: tuple[int, int] = (1, 1),
    border_cells: int = 0,
) -> list[PyramidLevel]:
    """Cell features for each cell size [image px], smallest cells first.

    The pixel maps are pooled once, into the smallest cells; every coarser
    level is the previous level's pooled (not yet normalised) maps resampled
    by area. Pooling is linear, so this equals pooling the pixels directly
    up to the resampling of cell borders, at a fraction of the cost.
    Levels whose map is smaller than ``min_cells`` (rows, columns) are skipped.
    Each map gets ``border_cells`` cells of zeros on every side (outside the
    image: no gradient, no colour), its cell (r, c) covering image pixels from
    ((c - border_cells) * cell_px, (r - border_cells) * cell_px).
    """
    img = _check_image(image)
    sizes = sorted(float(x) for x in cell_sizes_px)
    if border_cells < 0:
        raise ConfigError(f"feature_pyramid: border_cells must be >= 0, got {border_cells}")
    if not sizes or sizes[0] < 1.0:
        raise ConfigError(f"feature_pyramid: cell sizes must be >= 1 px, got {sizes[:1]}")
    h, w = img.shape[:2]
    cells = _sum_cells(_pixel_maps(img), sizes[0])
    levels = []
    for c in sizes:
        hc, wc = int(h / c), int(w / c)
        if hc < min_cells[0] or wc < min_cells[1]:
            break
        if (hc, wc) != cells.shape[1:3]:
            cells = _area_resize(cells, (wc, hc))
        levels.append(PyramidLevel(c, _normalise(cells, border_cells)))
    return levels
