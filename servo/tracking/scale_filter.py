"""DSST's scale filter for the correlation-filter cue (:mod:`servo.tracking.correlation`)."""

from __future__ import annotations

import cv2
import numpy as np
from scipy import fft

from servo.tracking.cf_features import CELL_PX, patch_features

SCALES = 17  # the scale filter's sizes about the current one (fDSST's 17) ...
SCALE_STEP = 1.02  # ... each this factor from the next (DSST's 1.02)
SCALE_SIGMA = 1.0  # the scale filter's label width [scale steps]
SCALE_MODEL_CELLS = 8  # the scale samples' longer side [cells]
SCALE_LEARNING_RATE = 0.025  # DSST's


def parabola_offset(before: float, peak: float, after: float) -> float:
    """The vertex's offset in [-0.5, 0.5] samples of the parabola through a peak sample
    and its two neighbours (0 where they are collinear)."""
    d = before - 2.0 * peak + after
    return 0.0 if abs(d) < 1e-12 else float(np.clip(0.5 * (before - after) / d, -0.5, 0.5))


class ScaleFilter:
    """DSST's one-dimensional scale filter (Danelljan et al. 2014): the target's box
    sampled at SCALES sizes about the current one, each resampled to one small grid and
    described by :func:`patch_features`; a linear correlation filter over the scale axis
    whose peak gives the size factor."""

    def __init__(self, size: np.ndarray) -> None:
        n = np.arange(SCALES) - SCALES // 2
        self.factors = SCALE_STEP ** n.astype(float)
        scale = SCALE_MODEL_CELLS * CELL_PX / float(np.max(size))
        self.sample_px = tuple(
            int(max(2, round(v * scale / CELL_PX)) * CELL_PX) for v in size
        )  # (w, h) of each sample, multiples of CELL_PX
        label = np.exp(-0.5 * (n / SCALE_SIGMA) ** 2)
        self._labelf = fft.fft(fft.ifftshift(label))
        self._window = np.hanning(SCALES + 2)[1:-1, None]
        self._num = self._den = None
        self._kept = None  # (samples' fft, scale steps found, centre) of the last estimate

    def _samples(self, rgb, centre, size) -> np.ndarray:
        """(SCALES, d) features of the boxes about ``centre`` at size x each factor,
        computed in one pass over the samples stacked into one column of patches."""
        w, h = self.sample_px
        u, v = float(centre[0]), float(centre[1])
        # the colour image's crop about the largest box (the grey levels are the samples')
        reach = 0.5 * size * self.factors[-1] + 2.0
        u0, v0 = max(int(u - reach[0]), 0), max(int(v - reach[1]), 0)
        u1 = min(int(u + reach[0]) + 2, rgb.shape[1])
        v1 = min(int(v + reach[1]) + 2, rgb.shape[0])
        if u1 - u0 < 2 or v1 - v0 < 2:  # the box left the image: sample it all
            u0, v0, u1, v1 = 0, 0, rgb.shape[1], rgb.shape[0]
        crop = rgb[v0:v1, u0:u1]
        # every sample's pixel positions in the crop, the samples stacked in one column:
        # one remap for all (SCALES * h, w)
        k = size[None, :] * self.factors[:, None] / np.array([w, h])  # image px per sample px
        x, y = np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32)
        map_u = (u - u0) + (x[None, None, :] - w / 2) * k[:, None, None, 0]
        map_v = (v - v0) + (y[None, :, None] - h / 2) * k[:, None, None, 1]
        map_u = np.broadcast_to(map_u, (SCALES, h, w)).reshape(SCALES * h, w)
        map_v = np.broadcast_to(map_v, (SCALES, h, w)).reshape(SCALES * h, w)
        colour = cv2.remap(crop, map_u.astype(np.float32), map_v.astype(np.float32),
                           cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        grey = cv2.cvtColor(colour, cv2.COLOR_RGB2GRAY).astype(np.float32)
        features = patch_features(grey, colour)
        return features.reshape(SCALES, -1) * self._window

    def estimate(self, rgb, centre, size) -> float:
        """The size factor the filter's peak gives about ``centre``; the samples are kept
        for :meth:`learn`."""
        zf = fft.fft(self._samples(rgb, centre, size), axis=0)
        response = np.real(fft.ifft((np.conj(self._num) * zf).sum(axis=1) / (self._den + 1e-2)))
        response = fft.fftshift(response)
        i = int(np.argmax(response))
        step = parabola_offset(*response[i - 1 : i + 2]) if 0 < i < SCALES - 1 else 0.0
        self._kept = (zf, i - SCALES // 2 + step, np.array(centre, float))
        return float(SCALE_STEP ** self._kept[1])

    def learn(self, rgb, centre, size, rate: float = SCALE_LEARNING_RATE) -> None:
        """Interpolate the filter's numerator and denominator at ``centre`` and ``size``.
        After :meth:`estimate` about the same centre, its samples are learnt with the
        label moved to the scale it found (the same samples, no second extraction)."""
        if self._kept is not None and np.allclose(self._kept[2], centre):
            xf, steps, _ = self._kept
            shift = np.exp(-2j * np.pi * fft.fftfreq(SCALES) * steps)
            labelf = self._labelf * shift
        else:
            xf, labelf = fft.fft(self._samples(rgb, centre, size), axis=0), self._labelf
        self._kept = None
        num = np.conj(labelf)[:, None] * xf
        den = (xf * np.conj(xf)).real.sum(axis=1)
        if self._num is None or rate >= 1.0:
            self._num, self._den = num, den
        else:
            self._num = (1 - rate) * self._num + rate * num
            self._den = (1 - rate) * self._den + rate * den
