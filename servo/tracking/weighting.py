"""Cue weighting schemes, [004 §4.3].

Every scheme returns weights (n,) summing to 1 over the cues, given each
cue's position estimate z_i (None when a cue found nothing) and the
predicted position.
"""

from __future__ import annotations

from collections import deque

import numpy as np

# Texture-based presets ([004 §4.3], scheme 2), by cue name; the correlation filter's
# (not a cue of the paper's) is added to the paper's four, the weights then normalised:
# it weighs as much as the four together, so the fused winners lie in its lobe.
CORRELATION_WEIGHT = 1.0
TEXTURED_WEIGHTS = {"colour": 0.25, "motion": 0.3, "ssd": 0.25, "variation": 0.2,
                    "correlation": CORRELATION_WEIGHT}  # fmt: skip
UNIFORM_REGION_WEIGHTS = {"colour": 0.45, "motion": 0.2, "ssd": 0.15, "variation": 0.2,
                          "correlation": CORRELATION_WEIGHT}  # fmt: skip


def _normalised(w: np.ndarray) -> np.ndarray:
    total = w.sum()
    return w / total if total > 0 else np.full(len(w), 1.0 / len(w))


class UniformWeighting:
    """Scheme 1: w_i = 1 / n."""

    name = "uniform"
    uses_estimates = False  # the cues' position estimates need not be computed for it

    def weights(self, names, estimates, predicted) -> np.ndarray:
        return np.full(len(names), 1.0 / len(names))


class TextureWeighting:
    """Scheme 2: preset weights for a textured or a uniform target region."""

    name = "texture"
    uses_estimates = False

    def __init__(self, textured: bool = True) -> None:
        self.textured = textured

    def weights(self, names, estimates, predicted) -> np.ndarray:
        table = TEXTURED_WEIGHTS if self.textured else UNIFORM_REGION_WEIGHTS
        return _normalised(np.array([table[n] for n in names], float))


class OneStepDistanceWeighting:
    """Scheme 3, [004 eqs. 11–12]: w_i inversely proportional to e_i = d_i / sum_j d_j,
    d_i = ||z_i - z_{k|k-1}||. A cue without an estimate gets no weight."""

    name = "one_step"
    uses_estimates = True

    def __init__(self, floor_px: float = 0.5) -> None:
        self.floor = floor_px  # a cue exactly on the prediction would get infinite weight

    def weights(self, names, estimates, predicted) -> np.ndarray:
        d = np.array(
            [
                np.inf if z is None else max(self.floor, np.linalg.norm(z - predicted))
                for z in estimates
            ]
        )
        finite = np.isfinite(d)
        if not finite.any():
            return np.full(len(names), 1.0 / len(names))
        e = np.where(finite, d / d[finite].sum(), np.inf)  # [004 eq. 12]
        return _normalised(np.where(finite, 1.0 / e, 0.0))


class HistoryWeighting:
    """Scheme 4, [004 eq. 13]: how often a cue agreed with the others over N cycles.

    a_ij = 1 when ||z_i - z_j|| < d_T; s_i = sum_j a_ij per cycle;
    S_i = sum of s_i over the last N cycles; w_i = S_i / sum_j S_j.
    """

    name = "history"
    uses_estimates = True

    def __init__(self, threshold_px: float = 5.0, cycles: int = 10) -> None:
        self.threshold = threshold_px
        self.history: deque = deque(maxlen=cycles)

    def weights(self, names, estimates, predicted) -> np.ndarray:
        n = len(names)
        s = np.zeros(n)
        for i in range(n):
            for j in range(n):
                if i != j and estimates[i] is not None and estimates[j] is not None:
                    s[i] += float(np.linalg.norm(estimates[i] - estimates[j]) < self.threshold)
        self.history.append(s)
        return _normalised(np.sum(self.history, axis=0))


WEIGHTINGS = {
    "uniform": UniformWeighting,
    "texture": TextureWeighting,
    "one_step": OneStepDistanceWeighting,
    "history": HistoryWeighting,
}
