"""Visual cues of the voting tracker, [004 §4.2] and [004 §4.4.2].

Each cue maps the window of attention to a response in [0, 255] per pixel
(the action space of response fusion) and to a position estimate (the first
moment of its response, or the SSD minimum). Inputs are RGB uint8 images and
float32 grey images; windows are :class:`servo.tracking.window.Window`.
"""

from __future__ import annotations

import cv2
import numpy as np

from servo.tracking.window import Window

MOTION_THRESHOLD_G = 10  # [004 eq. 8]: grey-level change that counts as motion
SSD_SIGMA_PX = 5.0  # [004 eq. 16]: s
TEMPLATE_UPDATE_FRAMES = 25  # [004 §4.2]: the SSD template is renewed on a 25-frame cycle ...
TEMPLATE_MIN_NCC = 0.65  # ... when the new patch still correlates this well with the old one
# (the most permissive threshold that keeps response fusion as reliable as without renewal
# on experiments/tracking_cues.py --runs 30: 0.5 / 0.55 / 0.6 / 0.65 / 0.7 give 25 / 26 /
# 27 / 28 / 28 of 30, renewing at about 70 / 60 / 45 / 27 / 11 % of the cycles' ends)
VARIATION_BLOCK_RATIO = 0.2  # [004 §4.4.2]: m = 0.2 x window size
TEXTURED_STD = 8.0  # mean sub-region standard deviation above which a target is textured
LUT_BINS = 128  # chromaticity quantisation of the colour cue's look-up table


def cell_table(bins: int) -> np.ndarray:
    """T (256 x 766,) int32 with T[c * 766 + S - 1] = floor(bins c / S) for a channel value c
    and S = R + G + B + 1: a pixel's chromaticity cell without a division per pixel (equal
    to the float32 floor(bins c / S) for every RGB triple, checked exhaustively for 16)."""
    return ((np.arange(256)[:, None] * bins) // np.arange(1, 767)[None, :]).astype(np.int32).ravel()


_CELL = cell_table(LUT_BINS)


def chromaticity(rgb: np.ndarray) -> np.ndarray:
    """(..., 2) chromatic coordinates (r, g) = (R, G) / (R + G + B) of RGB pixels [004 §4.2]."""
    rgb = rgb.astype(np.float32)
    s = rgb.sum(axis=-1, keepdims=True) + 1.0
    return rgb[..., :2] / s


def first_moment(response: np.ndarray, window: Window, min_mass: float = 255.0 * 4):
    """Response-weighted mean pixel (u, v) in image coordinates, or None when too weak."""
    # from the response's column and row sums: two passes over the window, not four
    columns = response.sum(axis=0, dtype=np.float64)
    mass = float(columns.sum())
    if mass < min_mass:
        return None
    rows = response.sum(axis=1, dtype=np.float64)
    return np.array(
        [
            window.u0 + float(columns @ np.arange(len(columns))) / mass,
            window.v0 + float(rows @ np.arange(len(rows))) / mass,
        ]
    )


class ColourCue:
    """Colour clusters in chromatic space trained on the target's region [004 eq. 14].

    Up to two clusters (k-means on (r, g)) that each hold a quarter of the
    target's pixels; a pixel's response falls from 255 at a cluster centre to
    0 at a Mahalanobis distance of 3.
    """

    name = "colour"

    def __init__(self) -> None:
        self.means: list[np.ndarray] = []
        self.inv_covs: list[np.ndarray] = []

    def train(self, rgb: np.ndarray, target: Window) -> None:
        """Cluster the target's chromaticity; keep the clusters that tell it from
        its surroundings (a ring around the target matches them little)."""
        h, w = target.shape
        core = Window(
            target.u0 + w // 5, target.v0 + h // 5, target.u1 - w // 5, target.v1 - h // 5
        )
        rg = chromaticity(rgb[core.slices]).reshape(-1, 2)
        k = min(3, max(1, len(rg) // 20))
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 1e-4)
        # k-means++ starts draw on OpenCV's global generator: seeded here, a track does not
        # depend on what ran before it in the process
        cv2.setRNGSeed(0)
        _, labels, centres = cv2.kmeans(
            rg.astype(np.float32), k, None, criteria, 3, cv2.KMEANS_PP_CENTERS
        )
        counts = np.bincount(labels.ravel(), minlength=k)
        H, W = rgb.shape[:2]
        ring = Window.around(
            ((target.u0 + target.u1) / 2, (target.v0 + target.v1) / 2), (3 * w, 3 * h), W, H
        )
        outside = np.ones(ring.shape, bool)
        outside[
            target.v0 - ring.v0 : target.v1 - ring.v0, target.u0 - ring.u0 : target.u1 - ring.u0
        ] = 0
        candidates = []
        for c in np.argsort(-counts):
            if counts[c] < 0.2 * len(rg):
                continue
            pts = rg[labels.ravel() == c]
            cov = np.cov(pts.T) + np.eye(2) * 1e-4  # floor: sensor noise, texture hue
            self.means, self.inv_covs = [centres[c].astype(np.float64)], [np.linalg.inv(cov)]
            self._build_lut()
            clutter = float((self.response_of(rgb[ring.slices])[outside] > 128).mean())
            candidates.append((clutter, counts[c], self.means[0], self.inv_covs[0]))
        candidates.sort(key=lambda c: (c[0] > 0.05, -c[1]))  # distinctive first, then big
        kept = [c for c in candidates if c[0] <= 0.05][:2] or candidates[:1]
        self.means = [c[2] for c in kept]
        self.inv_covs = [c[3] for c in kept]
        self._build_lut()

    def _response_exact(self, rg: np.ndarray) -> np.ndarray:
        out = np.zeros(rg.shape[:-1], np.float32)
        for mean, inv in zip(self.means, self.inv_covs, strict=True):
            d = rg - mean.astype(np.float32)
            m2 = d[..., 0] * (inv[0, 0] * d[..., 0] + inv[0, 1] * d[..., 1]) + d[..., 1] * (
                inv[1, 0] * d[..., 0] + inv[1, 1] * d[..., 1]
            )
            out = np.maximum(out, 255.0 * np.clip(1.0 - np.sqrt(m2) / 3.0, 0.0, 1.0))
        return out

    def _build_lut(self) -> None:
        """Response at the centre of each of LUT_BINS x LUT_BINS chromaticity cells."""
        c = (np.arange(LUT_BINS, dtype=np.float32) + 0.5) / LUT_BINS
        rg = np.stack(np.meshgrid(c, c, indexing="ij"), axis=-1)
        self.lut = self._response_exact(rg)
        self._lut_flat = self.lut.ravel()

    def response_of(self, rgb: np.ndarray) -> np.ndarray:
        """Response (H, W) float32 in [0, 255] for every pixel of ``rgb`` (table look-up).

        A pixel's cell is (floor(LUT_BINS R / S), floor(LUT_BINS G / S)) with
        S = R + G + B + 1, read from the integer table _CELL rather than
        divided per pixel (the same cells, three times faster).
        """
        r = rgb[..., 0].astype(np.intp)
        g = rgb[..., 1].astype(np.intp)
        s = r + g + rgb[..., 2]  # S - 1 in [0, 765]
        return self._lut_flat[_CELL[r * 766 + s] * LUT_BINS + _CELL[g * 766 + s]]

    def response(self, rgb, gray, prev_gray, window: Window, predicted, velocity) -> np.ndarray:
        return self.response_of(rgb[window.slices])

    def estimate(self, response: np.ndarray, window: Window):
        return first_moment(response, window)


def fill_gaps(mask: np.ndarray, size_px, fraction: float) -> np.ndarray:
    """``mask`` (h, w) bool with every gap shorter than ``fraction`` of the target's size
    closed along its columns and along its rows: a printed label (white, like the
    tablecloth, so the colour cue rejects it) between two bands of the target's colour
    becomes part of the target's colour region.

    size_px: the target's (width, height) [px]; a vertical gap closes when shorter than
    fraction x height, a horizontal one when shorter than fraction x width. Closing
    (dilation then erosion with a line) adds no pixel beyond the mask's extent."""
    m = mask.astype(np.uint8)
    # odd lengths: an even line's anchor is off its centre, and closing would shift by a pixel
    tall = 2 * max(1, int(round(fraction * float(size_px[1]) / 2))) + 1
    wide = 2 * max(1, int(round(fraction * float(size_px[0]) / 2))) + 1
    # outside the window counts as not approved (OpenCV's default border would let the
    # erosion keep what the dilation spread up to the window's edge); the erosion then
    # eats what touches the edge, which the original mask restores
    close = dict(borderType=cv2.BORDER_CONSTANT, borderValue=0)
    columns = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((tall, 1), np.uint8), **close)
    rows = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((1, wide), np.uint8), **close)
    return (columns | rows | m).astype(bool)


class MotionCue:
    """Temporal differencing with a fixed threshold G = 10, [004 eqs. 8, 9, 15]."""

    name = "motion"

    def train(self, rgb: np.ndarray, target: Window) -> None:
        pass

    def response(self, rgb, gray, prev_gray, window: Window, predicted, velocity) -> np.ndarray:
        if prev_gray is None:
            return np.zeros(window.shape, np.float32)
        diff = np.abs(gray[window.slices] - prev_gray[window.slices])
        return np.where(diff > MOTION_THRESHOLD_G, 255.0, 0.0).astype(np.float32)

    def estimate(self, response: np.ndarray, window: Window):
        return first_moment(response, window)


class SsdCue:
    """Correlation: SSD against a grey template [004 eq. 7], Gaussian response [004 eq. 16].

    The search area around the prediction grows with the estimated velocity.
    The template is renewed on a TEMPLATE_UPDATE_FRAMES cycle [004 §4.2] from the
    patch at the SSD peak, unless the drift guards refuse it (:meth:`renew`);
    a refused renewal waits for the next cycle.
    """

    name = "ssd"

    def __init__(self) -> None:
        self.template: np.ndarray | None = None
        self.template0: np.ndarray | None = None
        self.peak: np.ndarray | None = None
        self.score = np.inf
        self.frames = 0

    def train(self, rgb: np.ndarray, target: Window, gray: np.ndarray | None = None) -> None:
        if gray is None:
            gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
        self.template = gray[target.slices].copy()
        self.template0 = self.template.copy()
        self.frames = 0

    def reset(self) -> None:
        """Back to the first appearance, a new cycle (the target was found again)."""
        self.template = self.template0.copy()
        self.frames = 0

    def cycle_ends(self) -> bool:
        """Count a tracked frame; True on every TEMPLATE_UPDATE_FRAMES-th (the counter
        restarts whether or not the template is then renewed)."""
        self.frames += 1
        if self.frames < TEMPLATE_UPDATE_FRAMES:
            return False
        self.frames = 0
        return True

    def box_at(self, peak, width: int, height: int) -> Window:
        """The template-sized box centred on ``peak`` (u, v) [px] in a width x height image:
        at an SSD peak, exactly the patch the template matched best."""
        h, w = self.template.shape
        return Window.around(peak, (w, h), width, height)

    def renew(self, gray: np.ndarray, peak) -> bool:
        """Replace the template by the patch at ``peak`` (u, v) [px], this frame's SSD
        minimum, if the patch still looks like the template: normalised correlation
        >= TEMPLATE_MIN_NCC (a faster change is occlusion, a neighbour or misalignment
        more often than the target's own change, and is not learnt). A box clipped by
        the image border is refused. Returns whether the template was renewed."""
        box = self.box_at(peak, gray.shape[1], gray.shape[0])
        if box.shape != self.template.shape:
            return False
        patch = gray[box.slices]
        ncc = float(cv2.matchTemplate(patch, self.template, cv2.TM_CCOEFF_NORMED)[0, 0])
        if ncc < TEMPLATE_MIN_NCC:
            return False
        self.template = patch.copy()
        return True

    def locate(self, gray: np.ndarray, predicted, velocity):
        """SSD minimum (u, v) [px] in a search area around the prediction, and its score."""
        h, w = self.template.shape
        margin = 6 + 2.0 * float(np.linalg.norm(velocity))
        area = Window.around(
            predicted, (w + 2 * margin, h + 2 * margin), gray.shape[1], gray.shape[0]
        )
        search = gray[area.slices]
        if search.shape[0] < h or search.shape[1] < w:
            return None, np.inf
        ssd = cv2.matchTemplate(search, self.template, cv2.TM_SQDIFF)
        _, _, (mu, mv), _ = cv2.minMaxLoc(ssd)  # the minimum of the SSD surface
        peak = np.array([area.u0 + mu + (w - 1) / 2.0, area.v0 + mv + (h - 1) / 2.0])
        return peak, float(ssd[mv, mu]) / (h * w)

    def response(self, rgb, gray, prev_gray, window: Window, predicted, velocity) -> np.ndarray:
        self.peak, self.score = self.locate(gray, predicted, velocity)
        if self.peak is None:
            return np.zeros(window.shape, np.float32)
        # the Gaussian is separable: the outer product of its row and column factors
        u = np.arange(window.u0, window.u1, dtype=np.float32) - np.float32(self.peak[0])
        v = np.arange(window.v0, window.v1, dtype=np.float32) - np.float32(self.peak[1])
        s2 = np.float32(2 * SSD_SIGMA_PX**2)
        return np.outer(255.0 * np.exp(-(v**2) / s2), np.exp(-(u**2) / s2))

    def estimate(self, response: np.ndarray, window: Window):
        return None if self.peak is None else self.peak.copy()


def block_variances(gray: np.ndarray, m: int) -> np.ndarray:
    """(ceil(h / m), ceil(w / m)) float64 variance of each m x m block of ``gray`` (h, w)
    [004 eq. 10], the last row and column of blocks padded by repeating the edge pixels."""
    h, w = gray.shape
    H, W = -(-h // m) * m, -(-w // m) * m
    # edge padding (as numpy's "edge" mode; OpenCV's is ~10x faster on these small windows)
    padded = cv2.copyMakeBorder(gray, 0, H - h, 0, W - w, cv2.BORDER_REPLICATE)
    padded = padded.astype(np.float64)
    # block means: area resampling by a whole factor m is the mean of each m x m block;
    # E[x^2] - E[x]^2 in float64 (grey levels <= 255: no cancellation to fear)
    size = (W // m, H // m)
    mean = cv2.resize(padded, size, interpolation=cv2.INTER_AREA)
    mean_sq = cv2.resize(padded * padded, size, interpolation=cv2.INTER_AREA)
    return np.maximum(mean_sq - mean * mean, 0.0)


def expand_blocks(blocks: np.ndarray, m: int, shape: tuple[int, int]) -> np.ndarray:
    """Per-block values (bh, bw) repeated over their m x m pixels, cut to ``shape`` (h, w)."""
    bh, bw = blocks.shape
    out = cv2.resize(blocks, (bw * m, bh * m), interpolation=cv2.INTER_NEAREST)
    return out[: shape[0], : shape[1]]


def block_variance(gray: np.ndarray, m: int) -> np.ndarray:
    """Per-pixel variance of the m x m block each pixel falls in [004 eq. 10]."""
    return expand_blocks(block_variances(gray, m), m, gray.shape)


class VariationCue:
    """Intensity variation of m x m sub-regions [004 eqs. 10, 17], m = 0.2 x window size.

    A textured target expects large variation (response grows with the
    variance); a uniform one expects little (response 255 minus it). The
    texture level is judged once, on the target's first appearance.
    """

    name = "variation"

    def __init__(self) -> None:
        self.textured = True
        self.reference = 1.0

    def _m(self, window: Window) -> int:
        return max(2, int(round(VARIATION_BLOCK_RATIO * min(window.shape))))

    def train(self, rgb: np.ndarray, target: Window, gray: np.ndarray | None = None) -> None:
        if gray is None:
            gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
        var = block_variance(gray[target.slices], self._m(target))
        self.textured = float(np.sqrt(var).mean()) > TEXTURED_STD
        self.reference = max(float(np.median(var)), 1.0)

    def response(self, rgb, gray, prev_gray, window: Window, predicted, velocity) -> np.ndarray:
        m = self._m(window)
        var = block_variances(gray[window.slices], m)  # per block; repeated over its pixels
        level = np.clip(var / self.reference, 0.0, 1.0) * 255.0
        level = (level if self.textured else 255.0 - level).astype(np.float32)
        return expand_blocks(level, m, window.shape)

    def estimate(self, response: np.ndarray, window: Window):
        return first_moment(response, window)
