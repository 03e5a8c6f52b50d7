"""Scoring windows: every window of a pyramid level for several templates at once,
box regression, non-maximum suppression, overlap [004 §3.1].

The linear scores of every window of a level, for all props at once, are one
matrix product (:class:`TemplateBank`), so the search is exhaustive yet cheap.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from servo.errors import ConfigError
from servo.recognition.features import N_CHANNELS, PyramidLevel
from servo.recognition.templates import PropTemplate


class TemplateBank:
    """Several templates of equal height scored in one matrix product per level.

    Each template is padded with zero columns to the widest; the feature map
    gets as many zero columns on the right, so a narrower template keeps all
    its windows. For each row offset of the window the products of every
    column window of the map with every template row are one BLAS call.
    """

    def __init__(self, templates: list[PropTemplate]) -> None:
        if not templates:
            raise ConfigError("TemplateBank: no templates")
        rows = {t.shape[0] for t in templates}
        if len(rows) != 1:
            raise ConfigError(f"TemplateBank: templates of different heights {sorted(rows)}")
        self.rows = rows.pop()
        self.cols = np.array([t.shape[1] for t in templates])
        self.width = int(self.cols.max())
        self.biases = np.array([t.bias for t in templates], np.float32)
        n = len(templates)
        w = np.zeros((self.rows, self.width, N_CHANNELS, n), np.float32)
        for p, t in enumerate(templates):
            w[:, : t.shape[1], :, p] = t.weights
        # (rows * n, width * C): column window features -> per-row partial scores
        self.matrix = np.ascontiguousarray(
            w.transpose(0, 3, 1, 2).reshape(self.rows * n, self.width * N_CHANNELS)
        )

    def scores(self, level: PyramidLevel) -> list[np.ndarray]:
        """Per template, (Hc - rows + 1, Wc - cols + 1) decision values w.x + b of every
        window of the level (row, col: its top-left cell)."""
        f = level.features
        h, w, c = f.shape
        n = len(self.cols)
        out_h = h - self.rows + 1
        pad = self.width - int(self.cols.min())
        if out_h < 1 or w + pad < self.width:
            return [np.empty((0, 0), np.float32)] * n
        fp = np.concatenate([f, np.zeros((h, pad, c), np.float32)], axis=1) if pad else f
        x = sliding_window_view(fp, self.width, axis=1)  # (h, w_out, C, width)
        w_out = x.shape[1]
        x = np.ascontiguousarray(x.transpose(0, 1, 3, 2)).reshape(h * w_out, self.width * c)
        # matrix @ x.T, not x @ matrix.T: the same product, in the operand order
        # OpenBLAS's sgemm runs at a steady speed (see docs/recognition.md)
        partial = (self.matrix @ x.T).reshape(self.rows, n, h, w_out)
        acc = partial[0, :, :out_h].copy()
        for a in range(1, self.rows):
            acc += partial[a, :, a : a + out_h]
        acc += self.biases[:, None, None]
        return [
            acc[p, :, : max(0, w - int(cols) + 1)] if w >= cols else np.empty((0, 0), np.float32)
            for p, cols in enumerate(self.cols)
        ]


def regress_box(template: PropTemplate, box: np.ndarray, features: np.ndarray) -> np.ndarray:
    """The window's object box corrected by the template's box regression."""
    du, dv, dw, dh = template.box_coef @ features + template.box_intercept
    u0, v0, w, h = box
    cu, cv = u0 + w / 2 + du * h, v0 + h / 2 + dv * h
    w2, h2 = w * np.exp(dw), h * np.exp(dh)
    return np.array([cu - w2 / 2, cv - h2 / 2, w2, h2])


def clip_box(box: np.ndarray, shape: tuple[int, ...]) -> tuple[float, float, float, float]:
    u0, v0, w, h = box
    u1, v1 = min(u0 + w, shape[1]), min(v0 + h, shape[0])
    u0, v0 = max(u0, 0.0), max(v0, 0.0)
    return float(u0), float(v0), float(u1 - u0), float(v1 - v0)


def greedy_nms(boxes: np.ndarray, max_iou: float, n: int) -> list[int]:
    """Indices of up to ``n`` of the (M, 4) boxes, taken in order, each overlapping none
    taken before by more than ``max_iou``."""
    u0, v0 = boxes[:, 0], boxes[:, 1]
    u1, v1 = u0 + boxes[:, 2], v0 + boxes[:, 3]
    inter = np.maximum(0.0, np.minimum(u1[:, None], u1) - np.maximum(u0[:, None], u0)) * (
        np.maximum(0.0, np.minimum(v1[:, None], v1) - np.maximum(v0[:, None], v0))
    )
    area = boxes[:, 2] * boxes[:, 3]
    union = area[:, None] + area - inter
    overlaps = inter > max_iou * union  # IoU > max_iou, without dividing by an empty union
    free = np.ones(len(boxes), bool)
    chosen: list[int] = []
    while len(chosen) < n:
        left = np.flatnonzero(free)
        if not len(left):
            break
        i = int(left[0])
        chosen.append(i)
        free &= ~overlaps[i]
        free[i] = False
    return chosen


def iou(a, b) -> float:
    """Intersection over union of two (u0, v0, w, h) boxes."""
    u0, v0 = max(a[0], b[0]), max(a[1], b[1])
    u1, v1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    inter = max(0.0, u1 - u0) * max(0.0, v1 - v0)
    union = a[2] * a[3] + b[2] * b[3] - inter
    return inter / union if union > 0 else 0.0
