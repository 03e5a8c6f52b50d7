"""1-D search for image edges along the normals of projected model edges (paper 004 §5.3).

At each tracking node p_i the search visits pixels ``p_i + j * d`` for
``j in [-s, s]``, where ``d`` is the edge normal quantised to one of the four
directions {-45°, 0°, 45°, 90°}, and takes the first local maximum of the
intensity gradient along the normal, traversing both directions from the
node at once (the one nearest to the node; ties to the stronger). A parabola
through the maximum and its neighbours gives the sub-pixel position. The
result is the signed distance d_i along the true edge normal.
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from servo.errors import ConfigError

# The quantised normal directions (pixel steps): 0°, 45°, 90°, -45° (= 135°).
_DIRECTIONS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1]], dtype=int)
_DIRECTION_UNIT = _DIRECTIONS / np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)


class Gradient(NamedTuple):
    """Intensity gradient of an image per colour channel: gx, gy (H, W, C) float32 [levels / px]."""

    gx: np.ndarray
    gy: np.ndarray


def image_gradient(image: np.ndarray) -> Gradient:
    """Sobel gradient of each channel of an (H, W, 3) uint8 RGB or (H, W) grey image.

    Colour channels are kept apart: a yellow box on a light-blue cloth has
    almost no grey-level contrast, but a strong one in the blue channel.
    """
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] not in (1, 3):
        raise ConfigError(f"image must be (H, W, 3) RGB or (H, W) grey, got shape {img.shape}")
    f = img.astype(np.float32)
    gx = cv2.Sobel(f, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(f, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    if gx.ndim == 2:
        gx, gy = gx[:, :, None], gy[:, :, None]
    return Gradient(gx, gy)


class EdgeMatches(NamedTuple):
    """Per node: distance (N,) [px] along the normal, found (N,) bool, strength (N,)."""

    distance: np.ndarray
    found: np.ndarray
    strength: np.ndarray


def quantised_directions(normals: np.ndarray) -> np.ndarray:
    """Index (N,) into the four search directions closest (up to sign) to unit normals (N, 2)."""
    return np.argmax(np.abs(normals @ _DIRECTION_UNIT.T), axis=1)


def search_along_normals(
    gradient: Gradient,
    pixels: np.ndarray,
    normals: np.ndarray,
    search_range: int,
    threshold: float,
    half_length: int = 2,
    nearest: bool = True,
) -> EdgeMatches:
    """Nearest gradient maximum along each node's normal.

    Args:
        gradient: image gradient.
        pixels: (N, 2) [px] node positions (u, v).
        normals: (N, 2) unit image normals of the model edges.
        search_range: s, half-length of the search [steps].
        threshold: least gradient magnitude along the normal for an edge [levels / px].
        half_length: the gradient is averaged over 2 * half_length + 1 pixels
            along the edge direction (0: the single pixel).
        nearest: take the maximum nearest to the node (paper 004 §5.3);
            False: the strongest in range (for coarse pyramid levels, where
            the outline is the strongest edge left).
    """
    h, w = gradient.gx.shape[:2]
    n = len(pixels)
    if n == 0:
        z = np.zeros(0)
        return EdgeMatches(z, np.zeros(0, dtype=bool), z)
    q = quantised_directions(normals)
    step = _DIRECTIONS[q]  # (N, 2)
    j = np.arange(-search_range - 1, search_range + 2)  # one extra each side for maxima
    base = np.rint(pixels).astype(int)
    # pixel steps along the edge (perpendicular to the search direction)
    along_edge = np.column_stack([-step[:, 1], step[:, 0]])
    l = np.arange(-half_length, half_length + 1)
    u = (
        base[:, None, None, 0]
        + j[None, :, None] * step[:, None, None, 0]
        + l[None, None, :] * along_edge[:, None, None, 0]
    )
    v = (
        base[:, None, None, 1]
        + j[None, :, None] * step[:, None, None, 1]
        + l[None, None, :] * along_edge[:, None, None, 1]
    )
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    uc, vc = np.clip(u, 0, w - 1), np.clip(v, 0, h - 1)
    # signed gradient along the normal, averaged along the edge: an oriented edge
    # detector (texture not parallel to the model edge averages out); the
    # strongest colour channel
    gn = (
        gradient.gx[vc, uc] * normals[:, None, None, 0, None]
        + gradient.gy[vc, uc] * normals[:, None, None, 1, None]
    )  # (N, J, L, C)
    g = np.abs(np.where(inside[..., None], gn, 0.0).mean(axis=2)).max(axis=2)
    centre = g[:, 1:-1]
    is_max = (centre > g[:, :-2]) & (centre >= g[:, 2:]) & (centre > threshold)
    # nearest to the node; among equally near, the stronger (|j| then -strength)
    jj = j[1:-1]
    if nearest:
        rank = np.where(is_max, np.abs(jj)[None, :] * 1e6 - centre, np.inf)
    else:  # the strongest maximum in range
        rank = np.where(is_max, -centre, np.inf)
    best = np.argmin(rank, axis=1)
    found = np.isfinite(rank[np.arange(n), best])
    k = best + 1  # index into g
    rows = np.arange(n)
    g_m, g_0, g_p = g[rows, k - 1], g[rows, k], g[rows, k + 1]
    denom = g_m - 2 * g_0 + g_p
    offset = np.where(denom < 0, 0.5 * (g_m - g_p) / np.where(denom < 0, denom, -1.0), 0.0)
    offset = np.clip(offset, -0.5, 0.5)
    # signed distance along the true normal: steps times the step's projection on it,
    # plus the rounding of the node to its pixel
    along = np.einsum("ij,ij->i", step.astype(float), normals)
    rounding = np.einsum("ij,ij->i", base - pixels, normals)
    distance = (jj[best] + offset) * along + rounding
    return EdgeMatches(np.where(found, distance, 0.0), found, np.where(found, g_0, 0.0))
