"""Loss recovery of the voting tracker [004 §4.4.1]: finding the target again after a
loss, by the colour selector over the whole image and, with the correlation-filter cue,
by the filter's response over patches covering the image.

:class:`LossRecovery` is a part of :class:`servo.tracking.tracker.CueTracker` (a mixin:
it reads and resets the tracker's state) kept apart for length.
"""

from __future__ import annotations

import cv2
import numpy as np

from servo.tracking.correlation import LEARN_CONFIDENCE, TRUST_CONFIDENCE
from servo.tracking.window import ATTENTION_MARGIN, Window

REACQUIRE_APPEARANCE = 0.5  # likeness to the first appearance a candidate needs ...
REACQUIRE_COLOUR = 0.65  # ... and colour likeness (a same-coloured distractor has less)
MIN_SCALE, MAX_SCALE = 0.7, 1.6  # size of a reacquired target / its first size
SCALE_STEPS = np.array([0.8, 1.0, 1.25])  # scales tried about the one a blob's area gives


class LossRecovery:
    """The recovery half of :class:`~servo.tracking.tracker.CueTracker`."""

    def _reacquire(self, rgb: np.ndarray, gray8: np.ndarray) -> bool:
        """Colour selector over the whole image, candidates verified against the
        first appearance at several scales (the target may come back nearer or
        farther, and the size estimate from before the loss is not trusted).

        The candidates are the colour blobs and the pairs of blobs that fit in
        one target (a label between two coloured bands splits a target seen up
        close into two blobs, neither centred on it).
        """
        # The selector runs on every second pixel and row (a quarter of the look-ups; the
        # candidates are then verified at full resolution).
        mask = (self.colour.response_of(rgb[::2, ::2]) > 128).astype(np.uint8)
        # Join the pieces of a printed target (text, stripes) into one blob.
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((4, 4), np.uint8))
        _, _, stats, centroids = cv2.connectedComponentsWithStats(mask)
        # back to full-resolution pixels: half-resolution pixel i covers pixels 2i, 2i + 1
        stats = stats * np.array([2, 2, 2, 2, 4])
        centroids = 2.0 * centroids + 0.5
        area0 = self.size0[0] * self.size0[1] * self._support0
        best, best_score, best_scale = None, REACQUIRE_APPEARANCE, 1.0
        size_before = self.size.copy()
        for centre, area in self._candidates(stats, centroids, area0):
            # the blob's area gives the scale only roughly (closing, shading, the border)
            scales = np.clip(np.sqrt(area / area0) * SCALE_STEPS, MIN_SCALE, MAX_SCALE)
            for scale in sorted({round(float(s), 3) for s in scales}):
                self.size = self.size0 * scale
                ncc, similarity = self._likeness(rgb, gray8, centre)
                score = 0.5 * (ncc + similarity)
                if score > best_score and similarity >= REACQUIRE_COLOUR:
                    best_score, best_scale = score, scale
                    best = self._refine(gray8, centre)
        self.size = self.size0 * best_scale if best is not None else size_before
        if best is None:
            return False
        self._restart_at(best, gray8.shape)
        return True

    def _recover(self, rgb: np.ndarray, gray8: np.ndarray) -> bool:
        """Find the target after a loss. With the correlation filter: its response over
        patches covering the image, at the size before the loss, found where it is as
        sure as when it learns (LEARN_CONFIDENCE) and the colour mix there the target's
        (REACQUIRE_COLOUR, against its first or its latest reference); else the colour search
        (:meth:`_reacquire`), its find kept if the filter is sure enough there
        (TRUST_CONFIDENCE). Without the filter, the colour search alone."""
        if self.correlation is None:
            return self._reacquire(rgb, gray8)
        cf = self.correlation.filter
        found = cf.search(rgb, cf.search_grid(rgb.shape[:2]))
        if found is not None and cf.confidence(found) >= LEARN_CONFIDENCE:
            colour = max(
                self._likeness(rgb, gray8, found.centre, reference)[1]
                for reference in (self.hist0, self.hist_ref)
            )
            if colour >= REACQUIRE_COLOUR:  # of the target's colour mix, then or lately
                self._restart_at(found.centre, gray8.shape)
                return True
        size = self.size.copy()
        if self._reacquire(rgb, gray8):
            check = cf.evaluate(rgb, self.filter.position, self.size)
            if cf.confidence(check) >= TRUST_CONFIDENCE:
                return True
        self.size = cf.size = size
        return False

    def _restart_at(self, centre, shape: tuple[int, int]) -> None:
        """Resume tracking at ``centre`` (u, v) [px] of an image of ``shape`` (H, W), at
        self.size: the filter at rest there, the SSD template and the colour reference
        back to the first appearance."""
        if self.correlation is not None:
            self.correlation.filter.size = self.size.copy()
            self.correlation.last = None
        self.filter.reset(centre)
        self._weak_frames = 0
        self.ssd.reset()  # "after the target is located a template is initialized" [004 §4.4.2]
        self.hist_ref, self._ref_frames = self.hist0.copy(), 0
        self.attention = Window.around(centre, self.size * ATTENTION_MARGIN, shape[1], shape[0])

    def _candidates(self, stats: np.ndarray, centroids: np.ndarray, area0: float):
        """Candidate (centre (u, v) [px], area [px^2]): every colour blob, and every
        pair of blobs whose joint bounding box fits in the target at MAX_SCALE (the
        pair's area-weighted centroid and summed area); kept when the area is 0.3 to
        5 times the target's first colour area ``area0``.

        stats, centroids: as cv2.connectedComponentsWithStats returns them (label 0
        is the background)."""
        blobs = [
            (centroids[i], float(stats[i, cv2.CC_STAT_AREA]), stats[i, :4])
            for i in range(1, len(stats))
            if stats[i, cv2.CC_STAT_AREA] >= 0.05 * area0
        ]
        candidates = [(c, a) for c, a, _ in blobs]
        largest = self.size0 * MAX_SCALE
        for i, (ci, ai, bi) in enumerate(blobs):
            for cj, aj, bj in blobs[i + 1 :]:
                u0, v0 = min(bi[0], bj[0]), min(bi[1], bj[1])
                u1 = max(bi[0] + bi[2], bj[0] + bj[2])
                v1 = max(bi[1] + bi[3], bj[1] + bj[3])
                if u1 - u0 <= largest[0] and v1 - v0 <= largest[1]:
                    candidates.append(((ai * ci + aj * cj) / (ai + aj), ai + aj))
        return [(c, a) for c, a in candidates if 0.3 * area0 <= a <= 5.0 * area0]

    def _refine(self, gray8: np.ndarray, centre) -> np.ndarray:
        """The template's best match near a candidate blob's centroid."""
        template = self._scaled_template0()
        th, tw = template.shape
        area = Window.around(centre, (tw * 2, th * 2), gray8.shape[1], gray8.shape[0])
        search = gray8[area.slices]
        if search.shape[0] < th or search.shape[1] < tw:
            return np.asarray(centre, float)
        ncc = cv2.matchTemplate(search, template, cv2.TM_CCOEFF_NORMED)
        _, _, _, (mu, mv) = cv2.minMaxLoc(ncc)
        return np.array([area.u0 + mu + (tw - 1) / 2, area.v0 + mv + (th - 1) / 2])
