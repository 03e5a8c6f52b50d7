"""A kernelised correlation filter on gradient-orientation features: the 2-D tracker's
appearance cue for real video.

The filter is the KCF of Henriques et al. (2015): a ridge regression over all cyclic
shifts of a padded patch around the target, trained in the Fourier domain with a
Gaussian kernel; its response over a new patch peaks at the target's displacement. It is
not one of paper 004's cues [004 §4.2]; it votes beside them in response fusion
(:mod:`servo.tracking.tracker`), where it carries the target through changes of light and
background that the colour and SSD cues were not built for.

Features (:func:`servo.tracking.cf_features.patch_features`): per 4 x 4 pixel cell, a
9-bin histogram of unsigned gradient orientations weighted by magnitude (spatially
interpolated), normalised by the gradient energy of its 3 x 3 cell neighbourhood, plus
the mean-subtracted grey level and the chromaticity (r, g). OpenCV's own KCF gives
neither its response map nor a peak value to vote with or to judge its health, and no
scale: hence this one.

The patch is the target's size x 3 (PADDING 2, where KCF has 1.5: the targets of real
video move up to a third of their size a frame), resampled to 24 cells on its longer side.
Scale: DSST's one-dimensional scale filter (:mod:`servo.tracking.scale_filter`) about the
new centre.

Health: the response's peak against the running mean of the confident peaks
(:meth:`CorrelationFilter.confidence`): an occluded or lost target leaves a flat, low
response. The model learns only from confident frames, so an occluder is not learnt; the
cue (:class:`CorrelationCue`) votes only while the filter is sure enough.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import fft

from servo.tracking.cf_features import CELL_PX, patch_features
from servo.tracking.scale_filter import ScaleFilter, parabola_offset

PADDING = 2.0  # the patch is the target's size x (1 + PADDING) (KCF's 1.5)
PATCH_CELLS = 24  # the padded patch's longer side, resampled to this many cells
LAMBDA = 1e-4  # ridge regularisation (KCF)
KERNEL_SIGMA = 0.5  # Gaussian kernel bandwidth (KCF for HOG)
OUTPUT_SIGMA = 0.1  # label width as a share of the target's size (KCF: 0.1)
LEARNING_RATE = 0.02  # model interpolation per confident frame (KCF for HOG)
LEARN_CONFIDENCE = 0.5  # learn only while the peak is this share of the running mean ...
LEARN_ALONE = 0.7  # ... or this share where the other cues do not bear the target out
LOBE = 0.9  # the cue approves of the response above this share of its peak
TRUST_CONFIDENCE = 0.3  # the cue votes only while the peak is this share of it


@dataclass(frozen=True)
class CorrelationResult:
    """One evaluation: the target's centre (u, v) [image px], size (w, h) [px], the
    response's peak value, and the response (rows, cols) over the patch with the patch's
    placement: top-left (u, v) [image px] and pixels per response cell."""

    centre: np.ndarray
    size: np.ndarray
    peak: float
    response: np.ndarray
    origin: np.ndarray
    px_per_cell: np.ndarray


class CorrelationFilter:
    """KCF with Gaussian kernel on :func:`patch_features`, with DSST's scale filter.

    start(): train on the target's box; locate(): evaluate about a centre (or the best of
    several) at the current size, then the scale filter's size, returning a
    :class:`CorrelationResult`; search(): the best over many patches (after a loss);
    learn(): interpolate the model at a result's place.
    """

    def __init__(self) -> None:
        self.size: np.ndarray | None = None  # target (w, h) [px]
        self.mean_peak = 1.0
        self._model_xf = self._alphaf = None

    # ---------------------------------------------------------------- geometry
    def _grid(self, size: np.ndarray) -> None:
        """Fix the patch's cell grid from the first size: (rows, cols) cells, the label,
        the cosine window."""
        padded = size * (1.0 + PADDING)
        scale = PATCH_CELLS / float(padded.max())  # cells per image px
        cols = max(8, int(round(padded[0] * scale)))
        rows = max(8, int(round(padded[1] * scale)))
        self.cells = (rows, cols)
        sigma = np.sqrt(np.prod(size * scale)) * OUTPUT_SIGMA
        dv = fft.ifftshift(np.arange(rows) - rows // 2)[:, None]
        du = fft.ifftshift(np.arange(cols) - cols // 2)[None, :]
        label = np.exp(-0.5 * (du**2 + dv**2) / sigma**2)
        self._labelf = fft.rfft2(label)
        self._window = np.outer(np.hanning(rows), np.hanning(cols)).astype(np.float32)[..., None]

    def _features(self, rgb, centre, size) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The windowed features of the padded patch about ``centre`` for a target of
        ``size`` (w, h) [px], its origin (u, v) and pixels per cell (u, v)."""
        rows, cols = self.cells
        px_per_cell = size * (1.0 + PADDING) / np.array([cols, rows])
        origin = np.asarray(centre, float) - px_per_cell * np.array([cols, rows]) / 2
        # one affine warp samples the patch at CELL_PX pixels per cell (borders replicated)
        k = px_per_cell / CELL_PX
        warp = np.array([[1 / k[0], 0, -origin[0] / k[0]], [0, 1 / k[1], -origin[1] / k[1]]])
        shape = (cols * CELL_PX, rows * CELL_PX)
        flags = cv2.INTER_LINEAR
        c = cv2.warpAffine(rgb, warp, shape, flags=flags, borderMode=cv2.BORDER_REPLICATE)
        g = cv2.cvtColor(c, cv2.COLOR_RGB2GRAY).astype(np.float32)  # one warp, not two
        return patch_features(g, c) * self._window, origin, px_per_cell

    def _kernel(self, xf: np.ndarray, zf: np.ndarray, energy: float) -> np.ndarray:
        """rfft2 of the Gaussian kernel correlation of two maps (xf, zf their rfft2 over
        the first two axes; energy = |x|^2 + |z|^2)."""
        rows, cols = self.cells
        cross = fft.irfft2((xf * np.conj(zf)).sum(axis=2), s=(rows, cols))
        n = rows * cols * xf.shape[2]
        d = np.maximum(energy - 2.0 * cross, 0.0) / n
        return fft.rfft2(np.exp(-d / KERNEL_SIGMA**2))

    # ----------------------------------------------------------------- public
    def start(self, rgb: np.ndarray, box) -> None:
        """Train on the target's box (u0, v0, w, h) [px] of a frame (H, W, 3) uint8."""
        u0, v0, w, h = (float(b) for b in box)
        self.size = np.array([max(w, 4.0), max(h, 4.0)])
        self._grid(self.size)
        x, _, _ = self._features(rgb, (u0 + w / 2, v0 + h / 2), self.size)
        self._model_x = x
        self._model_xf = fft.rfft2(x, axes=(0, 1))
        self._alphaf = self._solve(self._model_xf, x)
        self.mean_peak, self._peaks = 1.0, 0
        self.scale = ScaleFilter(self.size)
        self.scale.learn(rgb, (u0 + w / 2, v0 + h / 2), self.size, rate=1.0)

    def _solve(self, xf: np.ndarray, x: np.ndarray) -> np.ndarray:
        energy = 2.0 * float((x * x).sum())
        return self._labelf / (self._kernel(xf, xf, energy) + LAMBDA)

    def evaluate(self, rgb, centre, size) -> CorrelationResult:
        """The response about ``centre`` (u, v) [px] for a target of ``size`` (w, h)."""
        z, origin, px_per_cell = self._features(rgb, centre, size)
        zf = fft.rfft2(z, axes=(0, 1))
        energy = float((self._model_x * self._model_x).sum() + (z * z).sum())
        kernelf = self._kernel(zf, self._model_xf, energy)
        response = fft.fftshift(fft.irfft2(self._alphaf * kernelf, s=self.cells))
        rows, cols = self.cells
        r, c = np.unravel_index(int(np.argmax(response)), response.shape)
        peak = float(response[r, c])
        dr, dc = _subcell(response, r, c)
        # the peak's displacement from the patch centre, in cells, to image pixels
        shift = np.array([c + dc - cols // 2, r + dr - rows // 2]) * px_per_cell
        return CorrelationResult(
            np.asarray(centre, float) + shift, np.asarray(size, float), peak, response,
            origin, px_per_cell,
        )  # fmt: skip

    def locate(self, rgb, centre, *others) -> CorrelationResult:
        """The translation filter's result about ``centre`` (u, v) [px] at the current
        size (or about whichever of ``centre`` and ``others`` gives the highest peak),
        then the scale filter's size about the new centre; updates nothing."""
        result = self.evaluate(rgb, centre, self.size)
        for other in others:
            candidate = self.evaluate(rgb, other, self.size)
            result = candidate if candidate.peak > result.peak else result
        factor = self.scale.estimate(rgb, result.centre, self.size)
        return CorrelationResult(result.centre, self.size * factor, result.peak,
                                 result.response, result.origin, result.px_per_cell)  # fmt: skip

    def search(self, rgb, centres) -> CorrelationResult | None:
        """The best result at the current size over patches about each of ``centres``
        (n, 2) (u, v) [px], re-evaluated about its own peak (a target found near a
        patch's border is then centred); None without centres."""
        best = None
        for centre in np.asarray(centres, float).reshape(-1, 2):
            result = self.evaluate(rgb, centre, self.size)
            if best is None or result.peak > best.peak:
                best = result
        if best is None:
            return None
        again = self.evaluate(rgb, best.centre, self.size)
        return again if again.peak >= best.peak else best

    def search_grid(self, shape: tuple[int, int]) -> np.ndarray:
        """(n, 2) patch centres (u, v) [px] that cover an image of ``shape`` (H, W) with
        overlapping patches: a step of a third of the padded patch's side, so that any
        target lies within a sixth of a patch from some patch's centre."""
        H, W = shape
        step = np.maximum(self.size * (1.0 + PADDING) / 3.0, 4.0)
        us = np.arange(step[0] / 2, W, step[0])
        vs = np.arange(step[1] / 2, H, step[1])
        return np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)

    def confidence(self, result: CorrelationResult) -> float:
        """The peak against the running mean of the confident peaks (about 1 while
        tracking; an occluded or lost target well under LEARN_CONFIDENCE)."""
        return result.peak / max(self.mean_peak, 1e-6)

    def learn(
        self,
        rgb,
        result: CorrelationResult,
        rate: float | None = None,
        least: float | None = None,
    ) -> None:
        """Adopt the result's size and interpolate the model at its centre, if the result
        is confident; the running mean of the peaks follows."""
        confidence = self.confidence(result)
        if self._peaks and confidence < (LEARN_CONFIDENCE if least is None else least):
            return
        rate = LEARNING_RATE if rate is None else rate
        self.size = result.size.copy()
        x, _, _ = self._features(rgb, result.centre, self.size)
        xf = fft.rfft2(x, axes=(0, 1))
        alphaf = self._solve(xf, x)
        self._model_x = (1 - rate) * self._model_x + rate * x
        self._model_xf = (1 - rate) * self._model_xf + rate * xf
        self._alphaf = (1 - rate) * self._alphaf + rate * alphaf
        self.scale.learn(rgb, result.centre, self.size)
        self._peaks += 1
        weight = 1.0 / min(self._peaks, 20)
        self.mean_peak = (1 - weight) * self.mean_peak + weight * result.peak


def _subcell(response: np.ndarray, r: int, c: int) -> tuple[float, float]:
    """Parabolic sub-cell offset (rows, cols) of the peak at (r, c) of a response."""
    rows, cols = response.shape
    dr = parabola_offset(response[(r - 1) % rows, c], response[r, c], response[(r + 1) % rows, c])
    dc = parabola_offset(response[r, (c - 1) % cols], response[r, c], response[r, (c + 1) % cols])
    return dr, dc


class CorrelationCue:
    """The correlation filter as a cue of the voting tracker: its response over the window
    of attention, in [0, 255] as the other cues' [004 §4.2], mapped so that the cue
    approves of the response above LOBE x this frame's peak (a few pixels about it), while
    the filter is sure enough (confidence at least TRUST_CONFIDENCE); an occluded target's
    flat response approves of nothing.

    After the fusion the tracker calls :meth:`learn` (at the filter's own peak: learning at
    the fused measurement let the other cues' approvals drift the model on real video)."""

    name = "correlation"

    def __init__(self) -> None:
        self.filter = CorrelationFilter()
        self.result: CorrelationResult | None = None
        self.last: np.ndarray | None = None  # where the filter last learnt (u, v) [px]

    @property
    def size(self) -> np.ndarray:
        """The filter's target size (w, h) [px]."""
        return self.filter.size

    def train(self, rgb: np.ndarray, target, gray: np.ndarray | None = None) -> None:
        """Start on the target's window (:class:`~servo.tracking.window.Window`); ``gray``
        is not needed (the filter takes the grey levels of its own patches)."""
        box = (target.u0, target.v0, target.u1 - target.u0, target.v1 - target.v0)
        self.filter.start(rgb, box)
        self.result, self.last = None, None

    def confidence(self) -> float:
        """The last response's peak against the running mean (0 before any)."""
        return 0.0 if self.result is None else self.filter.confidence(self.result)

    def response(self, rgb, gray, prev_gray, window, predicted, velocity) -> np.ndarray:
        predicted = np.asarray(predicted, float)
        centres = [predicted if self.last is None else self.last]
        if self.last is not None and np.linalg.norm(predicted - self.last) > 0.25 * min(
            self.filter.size
        ):
            # moving fast: about the motion model's prediction too, the surer of the two
            # (an erratic target is better sought where it was, a steady one where it goes)
            centres.append(predicted)
        self.result = r = self.filter.locate(rgb, *centres)
        rows, cols = r.response.shape
        centre = r.origin + r.px_per_cell * np.array([cols, rows]) / 2  # the patch's centre
        # window pixel (x, y) -> response cell: the displacement from the patch centre
        warp = np.array([
            [1 / r.px_per_cell[0], 0, (window.u0 - centre[0]) / r.px_per_cell[0] + cols // 2],
            [0, 1 / r.px_per_cell[1], (window.v0 - centre[1]) / r.px_per_cell[1] + rows // 2],
        ])  # fmt: skip
        h, w = window.shape
        if self.confidence() < TRUST_CONFIDENCE or r.peak <= 0.0:
            return np.zeros((h, w), np.float32)
        # 255 x (r / peak - 2 LOBE + 1) / (2 (1 - LOBE)): 127.5 at LOBE x the peak
        gain = 255.0 / (2.0 * (1.0 - LOBE) * r.peak)
        level = (gain * (r.response - (2.0 * LOBE - 1.0) * r.peak)).astype(np.float32)
        out = cv2.warpAffine(level, warp, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                             borderMode=cv2.BORDER_CONSTANT, borderValue=0)  # fmt: skip
        return np.clip(out, 0.0, 255.0, out=out)

    def estimate(self, response: np.ndarray, window):
        """The filter's peak (u, v) [px] while it is sure enough (TRUST_CONFIDENCE)."""
        if self.result is None or self.confidence() < TRUST_CONFIDENCE:
            return None
        return self.result.centre.copy()

    def learn(self, rgb: np.ndarray, z, corroborated: bool = True) -> None:
        """Learn at ``z`` (u, v) [px] (the filter's own peak if None), with the size the
        scale filter found, if this frame's peak was confident: LEARN_CONFIDENCE where
        the other cues bear the target out (``corroborated``), LEARN_ALONE where not (a
        filter that has slid onto another object must not learn it)."""
        if self.result is None:
            return
        r = self.result
        centre = r.centre if z is None else np.asarray(z, float)
        self.last = centre.copy()
        least = LEARN_CONFIDENCE if corroborated else LEARN_ALONE
        at = CorrelationResult(centre, r.size, r.peak, r.response, r.origin, r.px_per_cell)
        self.filter.learn(rgb, at, least=least)
