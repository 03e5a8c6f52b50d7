"""1-D search for image edges along the normals of projected model edges [004 §5.3].

At each tracking node p_i the search visits pixels ``p_i + j * d`` for
``j in [-s - 2, s + 2]``, where ``d`` is the edge normal quantised to one of the
four directions {-45°, 0°, 45°, 90°}. The intensity is averaged over a few
pixels along the edge (texture not parallel to the model edge averages out),
and the edge strength between two neighbouring samples is their difference
(per colour channel, the strongest; levels per pixel of the true normal).
The search takes the local maximum of strength nearest to the node
(traversing both directions at once; ties to the stronger), with the
sub-pixel position from a parabola through it and its neighbours. The result
is the signed distance d_i along the true edge normal.

Differences of neighbouring samples locate a step between the two pixels it
separates; a wider derivative kernel (Sobel's central difference) mixes in
the shading or print next to an outline and pulls the maximum towards it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from servo.errors import ConfigError

# The quantised normal directions (pixel steps): 0°, 45°, 90°, -45° (= 135°).
_DIRECTIONS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1]], dtype=int)
_DIRECTION_UNIT = _DIRECTIONS / np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)


def search_image(image: np.ndarray) -> np.ndarray:
    """(H, W, C) float32 intensities of an (H, W, 3) uint8 RGB or (H, W) grey image.

    Colour channels are kept apart: a yellow box on a light-blue cloth has
    almost no grey-level contrast, but a strong one in the blue channel.
    """
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.ndim != 3 or img.shape[2] not in (1, 3):
        raise ConfigError(f"image must be (H, W, 3) RGB or (H, W) grey, got shape {img.shape}")
    return img.astype(np.float32)


class EdgeMatches(NamedTuple):
    """Per node: distance (N,) [px] along the normal, found (N,) bool, strength (N,), and
    contrast (N, C): the edge's intensity step per channel in the normal's direction
    (levels; beyond the edge minus before it)."""

    distance: np.ndarray
    found: np.ndarray
    strength: np.ndarray
    contrast: np.ndarray


def quantised_directions(normals: np.ndarray) -> np.ndarray:
    """Index (N,) into the four search directions closest (up to sign) to unit normals (N, 2)."""
    return np.argmax(np.abs(normals @ _DIRECTION_UNIT.T), axis=1)


def search_along_normals(
    image: np.ndarray,
    pixels: np.ndarray,
    normals: np.ndarray,
    search_range: int,
    threshold: float,
    half_length: int = 2,
    nearest: bool = True,
    expected: np.ndarray | None = None,
    curvature: np.ndarray | None = None,
    min_cosine: float = 0.0,
) -> EdgeMatches:
    """Nearest edge-strength maximum along each node's normal.

    Args:
        image: (H, W, C) float32 intensities (:func:`search_image`).
        pixels: (N, 2) [px] node positions (u, v).
        normals: (N, 2) unit image normals of the model edges.
        search_range: s: edges are sought up to s steps from the node.
        threshold: least edge strength [levels / px].
        half_length: intensities are averaged over 2 * half_length + 1 pixels
            along the edge direction (0: the single pixel).
        nearest: take the maximum nearest to the node [004 §5.3];
            False: the strongest in range (for coarse pyramid levels, where
            the outline is the strongest edge left).
        expected: (N, C) the contrast each node's edge had before (NaN rows:
            unknown); maxima of the opposite polarity (a negative dot product
            with it) are passed over, as a moving-edge site keeps to the
            contrast it tracks (a printed ring inside a can's lid runs beside
            its outline, dark to light where the outline is light to dark).
        min_cosine: with ``expected``, a maximum is kept only where the cosine
            between its contrast and the expected one (as colour vectors)
            exceeds this; 0 keeps every maximum of the same polarity.
        curvature: (N,) [1/px] how the model edge bends towards each node's
            normal (:func:`servo.pose.nodes.project_nodes`; None: straight).
            The samples averaged along the edge lie on a straight line, so on
            a curved edge they meet it displaced by c l^2 / 2 at l px from the
            node, and the averaged step sits c <l^2> / 2 towards the bend;
            that is taken off the distance.
    """
    h, w = image.shape[:2]
    n = len(pixels)
    if n == 0:
        z = np.zeros(0)
        return EdgeMatches(z, np.zeros(0, dtype=bool), z, np.zeros((0, image.shape[2])))
    q = quantised_directions(normals)
    step = _DIRECTIONS[q]  # (N, 2)
    # samples j = -s-2 .. s+2; their differences lie at -s-3/2 .. s+3/2: the positions
    # within s + 1/2 of the node, and one more each side to tell a maximum
    j = np.arange(-search_range - 2, search_range + 3)
    base = np.rint(pixels).astype(int)
    # sample offsets (L, 4, J) per direction: j steps along it, l pixel steps along the edge
    # (perpendicular to the search direction)
    l = np.arange(-half_length, half_length + 1)
    along_edge = np.column_stack([-_DIRECTIONS[:, 1], _DIRECTIONS[:, 0]])
    off_u = l[:, None, None] * along_edge[None, :, 0, None] + j * _DIRECTIONS[None, :, 0, None]
    off_v = l[:, None, None] * along_edge[None, :, 1, None] + j * _DIRECTIONS[None, :, 1, None]
    u = base[None, :, 0, None] + off_u[:, q]  # (L, N, J)
    v = base[None, :, 1, None] + off_v[:, q]
    reach = search_range + 2 + half_length  # the farthest sample from a node, per axis
    interior = bool(
        np.all((base >= reach) & (base < np.array([w, h]) - reach))
    )  # every sample in the image
    if not interior:
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        u, v = np.clip(u, 0, w - 1), np.clip(v, 0, h - 1)
    # gather whole pixels (C float32 as one opaque item: one lookup per sample, not C)
    channels = image.shape[2]
    image_rows = np.ascontiguousarray(image, dtype=np.float32).reshape(h * w, channels)
    items = image_rows.view(np.dtype((np.void, 4 * channels))).reshape(-1)
    samples = np.take(items, v * w + u).view(np.float32).reshape(*u.shape, channels)
    # the mean difference along the edge (N, J - 1, C); on 8-bit images the sums and
    # differences are exact, so equal strengths (a plateau) compare equal
    if interior:
        total = samples.sum(axis=0)  # (N, J, C)
        mean_diff = (total[:, 1:] - total[:, :-1]) / len(l)
    else:  # a difference needs both its samples in the image
        diff = samples[:, :, 1:] - samples[:, :, :-1]
        diff *= (inside[:, :, 1:] & inside[:, :, :-1])[..., None]
        mean_diff = diff.sum(axis=0) / len(l)
    # strength at j + 1/2: |mean difference along the edge|, strongest channel, per pixel
    # of the step (a diagonal step is sqrt(2) px long)
    step_px = np.hypot(step[:, 0], step[:, 1])
    strength = np.abs(mean_diff)
    g = strength[..., 0]
    for c in range(1, channels):  # (np.max over a short last axis is slow)
        g = np.maximum(g, strength[..., c])
    g = g / step_px[:, None]  # (N, J - 1)
    centre = g[:, 1:-1]
    position = j[1:-2] + 0.5  # of centre's columns, in steps from the node
    is_max = (centre > g[:, :-2]) & (centre >= g[:, 2:]) & (centre > threshold)
    # the contrast in the true normal's direction (the quantised step may point against it)
    along = np.einsum("ij,ij->i", step.astype(float), normals)
    contrast = mean_diff[:, 1:-1] * np.sign(along)[:, None, None]  # (N, J - 3, C)
    if expected is not None:
        known = np.all(np.isfinite(expected), axis=1)
        reference = np.where(known[:, None], expected, 0.0)[:, :, None]  # (N, C, 1)
        dot = np.matmul(contrast, reference)[..., 0]  # (N, J - 3)
        if min_cosine == 0.0:  # the polarity alone: no norms needed
            agrees = dot > 0
        else:
            ref_norm = np.linalg.norm(reference[..., 0], axis=1)[:, None]
            agrees = dot > min_cosine * np.linalg.norm(contrast, axis=2) * ref_norm
        is_max &= agrees | ~known[:, None]
    # nearest to the node; among equally near, the stronger (|position| then -strength)
    if nearest:
        rank = np.where(is_max, np.abs(position)[None, :] * 1e6 - centre, np.inf)
    else:  # the strongest maximum in range
        rank = np.where(is_max, -centre, np.inf)
    best = np.argmin(rank, axis=1)
    rows = np.arange(n)
    found = np.isfinite(rank[rows, best])
    k = best + 1  # index into g
    g_m, g_0, g_p = g[rows, k - 1], g[rows, k], g[rows, k + 1]
    denom = g_m - 2 * g_0 + g_p
    offset = np.where(denom < 0, 0.5 * (g_m - g_p) / np.where(denom < 0, denom, -1.0), 0.0)
    offset = np.clip(offset, -0.5, 0.5)
    # signed distance along the true normal: steps times the step's projection on it,
    # plus the rounding of the node to its pixel
    rounding = np.einsum("ij,ij->i", base - pixels, normals)
    distance = (position[best] + offset) * along + rounding
    if curvature is not None and half_length > 0:
        # the samples at l steps f along the edge meet the curve c (l f.t)^2 / 2 towards
        # the bend; the averaged step sits at the mean of that
        tangent = np.column_stack([normals[:, 1], -normals[:, 0]])
        f_t = np.einsum("ij,ij->i", along_edge[q].astype(float), tangent)
        mean_l2 = half_length * (half_length + 1) / 3.0  # <l^2>, l = -h..h
        distance = distance - 0.5 * curvature * mean_l2 * f_t**2
    return EdgeMatches(
        np.where(found, distance, 0.0),
        found,
        np.where(found, g_0, 0.0),
        np.where(found[:, None], contrast[rows, best], 0.0),
    )


def gradient_angles(
    image: np.ndarray, pixels: np.ndarray, normals: np.ndarray, threshold: float
) -> tuple[np.ndarray, np.ndarray]:
    """Angle [deg] between each node's normal and the image gradient at its pixel.

    The gradient is the 3 x 3 Sobel of the strongest colour channel at the pixel
    nearest each node; the angle is taken modulo 180° (an edge's polarity does not
    matter), in [0, 90]. Returns (angles (N,), strong (N,) bool: gradient strength above
    ``threshold`` [levels / px], the nodes the angle means something at).
    """
    h, w = image.shape[:2]
    u = np.clip(np.rint(pixels[:, 0]).astype(int), 1, w - 2)
    v = np.clip(np.rint(pixels[:, 1]).astype(int), 1, h - 2)
    img = np.asarray(image, dtype=np.float32)

    def at(dv: int, du: int) -> np.ndarray:
        return img[v + dv, u + du]  # (N, C)

    gx = at(-1, 1) + 2 * at(0, 1) + at(1, 1) - at(-1, -1) - 2 * at(0, -1) - at(1, -1)
    gy = at(1, -1) + 2 * at(1, 0) + at(1, 1) - at(-1, -1) - 2 * at(-1, 0) - at(-1, 1)
    magnitude = np.hypot(gx, gy)  # (N, C); Sobel gives 8 per level/px of a ramp
    best = np.argmax(magnitude, axis=1)
    rows = np.arange(len(best))
    gx, gy, magnitude = gx[rows, best], gy[rows, best], magnitude[rows, best]
    cos = np.abs(gx * normals[:, 0] + gy * normals[:, 1]) / np.maximum(magnitude, 1e-9)
    angles = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
    return angles, magnitude > 8.0 * threshold
