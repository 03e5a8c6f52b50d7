"""View-based recognition with one linear SVM per prop, searched over a scale pyramid
(paper 004 §3.1, Fig. 2).

Each prop's classifier sees a window of cell features (features.py): the
object, ``height_cells`` cells tall and as wide as its median aspect, plus a
margin of one cell of surroundings. Detection slides every classifier over
every level of the feature pyramid; the linear scores of every window of a
level, for all props at once, are one matrix product (TemplateBank), so the
search is exhaustive yet cheap.

The confidence of a window is the SVM's decision value w.x + b: the distance
to the hyperplane divided by the margin 1 / |w|, comparable across
classifiers (Fig. 2): > 1 a positive beyond the margin, below 1 uncertain.
``detect`` returns the prop's best window when its confidence reaches
``RecognitionConfig.threshold``, else None ("I did not find the cup"). The
window is then corrected by a linear box regression (centre, width and
height) learnt from jittered training windows, since the pyramid's steps
(19 % in scale, one cell in position) are too coarse for the pose
initialiser, which reads the object's distance from the window's size.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from servo.errors import ConfigError, ModelError
from servo.interfaces import CameraFrame, Detection
from servo.objects import object_models
from servo.recognition.features import N_CHANNELS, PyramidLevel, feature_pyramid


@dataclass(frozen=True)
class RecognitionConfig:
    """Recognition parameters.

    Attributes:
        height_cells: object height in the classifier's window [cells].
        margin_cells: surroundings around the object in the window [cells].
        border_cells: zero cells around every level's map, so that a window
            may reach past the image edge (its margin, and a truncated
            object's missing part) [cells].
        min_object_px, max_object_px: range of object heights searched [px]
            (the props the mission and the evaluation look for are >= 15 px
            tall; searching down to 10 px added two levels that cost as much
            as all the others and no accuracy on the tuning scenes).
        levels_per_octave: pyramid levels per halving of the cell size.
        proposals: best windows of the linear SVM that the kernel SVM re-scores.
        threshold: confidence a window needs to count as found.
    """

    height_cells: int = 6
    margin_cells: int = 1
    border_cells: int = 2
    min_object_px: float = 14.0
    max_object_px: float = 180.0
    levels_per_octave: int = 4
    proposals: int = 6
    threshold: float = 0.5

    def __post_init__(self) -> None:
        if (
            self.height_cells < 2
            or self.margin_cells < 0
            or self.border_cells < 0
            or self.levels_per_octave < 1
        ):
            raise ConfigError(f"RecognitionConfig: invalid window or pyramid: {self}")
        if not 0 < self.min_object_px < self.max_object_px:
            raise ConfigError(
                f"RecognitionConfig: need 0 < min_object_px < max_object_px, got {self}"
            )

    def cell_sizes_px(self) -> np.ndarray:
        """Cell sizes [px] of the pyramid levels, smallest first."""
        lo = self.min_object_px / self.height_cells
        n = int(np.floor(np.log2(self.max_object_px / self.min_object_px) * self.levels_per_octave))
        return lo * 2.0 ** (np.arange(n + 1) / self.levels_per_octave)


@dataclass(frozen=True)
class KernelSvm:
    """A fitted RBF-kernel SVM on PCA-projected features:
    f(x) = sum_i coef_i exp(-gamma |P (x - mean) - v_i|^2) + bias.

    mean: (D,); projection: (d, D) principal axes; vectors: (n, d) support
    vectors; coef: (n,) dual coefficients (y_i alpha_i).
    """

    mean: np.ndarray
    projection: np.ndarray
    vectors: np.ndarray
    coef: np.ndarray
    bias: float
    gamma: float

    def decision(self, x: np.ndarray) -> np.ndarray:
        """(M,) decision values of the rows of x (M, D)."""
        x = (np.atleast_2d(np.asarray(x, np.float32)) - self.mean) @ self.projection.T
        d2 = (
            np.square(x).sum(axis=1)[:, None]
            - 2.0 * x @ self.vectors.T
            + np.square(self.vectors).sum(axis=1)[None]
        )
        return np.exp(-self.gamma * np.maximum(d2, 0.0)) @ self.coef + self.bias

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {
            f"{prefix}mean": self.mean,
            f"{prefix}projection": self.projection,
            f"{prefix}vectors": self.vectors,
            f"{prefix}coef": self.coef,
            f"{prefix}bias": np.array(self.bias),
            f"{prefix}gamma": np.array(self.gamma),
        }

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str) -> KernelSvm:
        return cls(
            np.asarray(arrays[f"{prefix}mean"], np.float32),
            np.asarray(arrays[f"{prefix}projection"], np.float32),
            np.asarray(arrays[f"{prefix}vectors"], np.float32),
            np.asarray(arrays[f"{prefix}coef"], np.float32),
            float(arrays[f"{prefix}bias"]),
            float(arrays[f"{prefix}gamma"]),
        )


@dataclass
class PropTemplate:
    """One prop's classifier.

    Attributes:
        label: prop name.
        width_cells: object width in the window [cells].
        weights: (rows, cols, N_CHANNELS) float32 SVM weights over the window.
        bias: SVM offset.
        box_coef: (4, rows * cols * N_CHANNELS) box regression: window features
            -> (du, dv) centre shift over the window's object height, and
            log width and log height ratios; box_intercept: (4,).
        train_seconds: fitting time (features, SVM, mining, regression).
        verifier: the kernel SVM that re-scores the linear SVM's best windows
            (its decision value is the confidence); None: the linear score is.
    """

    label: str
    width_cells: int
    weights: np.ndarray
    bias: float
    box_coef: np.ndarray
    box_intercept: np.ndarray
    train_seconds: float = 0.0
    verifier: KernelSvm | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.weights.shape[0], self.weights.shape[1]

    def to_arrays(self) -> dict[str, np.ndarray]:
        verifier = {} if self.verifier is None else self.verifier.to_arrays("verifier_")
        return {
            **verifier,
            "label": np.array(self.label),
            "width_cells": np.array(self.width_cells),
            "weights": self.weights,
            "bias": np.array(self.bias),
            "box_coef": self.box_coef,
            "box_intercept": self.box_intercept,
            "train_seconds": np.array(self.train_seconds),
        }

    @classmethod
    def from_arrays(cls, arrays: dict) -> PropTemplate:
        weights = np.asarray(arrays["weights"], np.float32)
        if weights.ndim != 3 or weights.shape[2] != N_CHANNELS:
            raise ModelError(f"recognition template: weights of shape {weights.shape}")
        return cls(
            str(arrays["label"]),
            int(arrays["width_cells"]),
            weights,
            float(arrays["bias"]),
            np.asarray(arrays["box_coef"], np.float32),
            np.asarray(arrays["box_intercept"], np.float32),
            float(arrays["train_seconds"]),
            KernelSvm.from_arrays(arrays, "verifier_") if "verifier_vectors" in arrays else None,
        )


def template_shape(config: RecognitionConfig, width_cells: int) -> tuple[int, int]:
    """(rows, cols) of a window [cells]: the object plus the margin on every side."""
    m = config.margin_cells
    return config.height_cells + 2 * m, width_cells + 2 * m


def window_box(config: RecognitionConfig, width_cells: int, cell_px, row, col) -> np.ndarray:
    """(u0, v0, w, h) [px] of the object box of the window at cell (row, col) of a level
    (the map's cells, its border included: see RecognitionConfig.border_cells); for M
    windows, cell_px, row and col are (M,) arrays and the result is (4, M)."""
    m = config.margin_cells - config.border_cells
    return np.array(
        [
            (col + m) * cell_px,
            (row + m) * cell_px,
            width_cells * cell_px,
            config.height_cells * cell_px,
        ]
    )


def window_features(level: PyramidLevel, row: int, col: int, shape: tuple[int, int]) -> np.ndarray:
    """The flattened features of the window at (row, col), or None if it leaves the map."""
    rows, cols = shape
    f = level.features
    if row < 0 or col < 0 or row + rows > f.shape[0] or col + cols > f.shape[1]:
        return None
    return f[row : row + rows, col : col + cols].reshape(-1)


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
        # matrix @ x.T, not x @ matrix.T: the same product, but OpenBLAS's sgemm
        # takes this operand order at a steady speed, where the other one
        # ran 2-2.7 times slower in a fresh process (measured at 320 x 240)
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


@dataclass(frozen=True)
class Candidate:
    """The best window of one classifier in one image."""

    label: str
    box: np.ndarray  # (4,) [px] after box regression
    confidence: float
    rival: str | None = None  # a prop whose classifier is more confident on this window


class SvmDetector:
    """ObjectDetector of servo.interfaces over per-prop SVM templates.

    Args:
        templates: label -> PropTemplate; labels not given are loaded on
            first use by ``loader`` (e.g. envs.training's cache).
        config: the configuration the templates were trained with.
        rivals: props whose classifiers compete for each window (default:
            every known object, servo.objects).
    """

    def __init__(
        self,
        templates: dict[str, PropTemplate] | None = None,
        loader: Callable[[str], PropTemplate] | None = None,
        config: RecognitionConfig | None = None,
        rivals: tuple[str, ...] | None = None,
    ) -> None:
        self.templates = dict(templates or {})
        if rivals is None:
            rivals = tuple(self.templates) if loader is None else tuple(object_models())
        self.rivals = tuple(rivals)
        self.loader = loader
        self.config = config or RecognitionConfig()
        self.last_seconds = 0.0

    def template(self, label: str) -> PropTemplate:
        if label not in self.templates:
            if self.loader is None:
                raise ModelError(
                    f"no recognition model for '{label}'; models: {', '.join(self.templates)}"
                )
            self.templates[label] = self.loader(label)
        return self.templates[label]

    def pyramid(self, image: np.ndarray) -> list[PyramidLevel]:
        min_rows = self.config.height_cells + 2 * self.config.margin_cells
        return feature_pyramid(
            image,
            self.config.cell_sizes_px(),
            (min_rows, min_rows // 2),
            border_cells=self.config.border_cells,
        )

    def proposals(
        self, levels: list[PyramidLevel], template: PropTemplate, n: int
    ) -> list[tuple[float, int, int, int]]:
        """The ``n`` best windows (linear score, level, row, col), none overlapping another
        by more than 0.3 IoU, best first."""
        return self.proposals_many(levels, [template], n)[template.label]

    def proposals_many(
        self, levels: list[PyramidLevel], templates: list[PropTemplate], n: int
    ) -> dict[str, list[tuple[float, int, int, int]]]:
        """``proposals`` of several templates, scored together (TemplateBank)."""
        bank = TemplateBank(templates)
        cell = np.array([lv.cell_px for lv in levels])
        found: list[list[tuple[np.ndarray, ...]]] = [[] for _ in templates]
        for k, level in enumerate(levels):
            for p, s in enumerate(bank.scores(level)):
                if s.size == 0:
                    continue
                flat = s.ravel()
                top = np.argpartition(-flat, min(n, flat.size - 1))[:n]
                r, c = np.divmod(top, s.shape[1])
                found[p].append((flat[top], np.full(len(top), k), r, c))
        out = {}
        for t, parts in zip(templates, found, strict=True):
            if not parts:
                out[t.label] = []
                continue
            score, k, r, c = (np.concatenate(x) for x in zip(*parts, strict=True))
            order = np.lexsort((c, r, k, score))[::-1]  # best first (ties: level, row, col)
            score, k, r, c = score[order], k[order], r[order], c[order]
            boxes = window_box(self.config, t.width_cells, cell[k], r, c).T  # (M, 4)
            out[t.label] = [
                (float(score[i]), int(k[i]), int(r[i]), int(c[i]))
                for i in _greedy_nms(boxes, 0.3, n)
            ]
        return out

    def _confidence(self, template: PropTemplate, feats: np.ndarray, linear) -> np.ndarray:
        if template.verifier is not None:
            return template.verifier.decision(feats)
        return np.asarray(linear, float)

    def refine(
        self, levels: list[PyramidLevel], template: PropTemplate, k: int, row: int, col: int
    ) -> tuple[float, int, int, int]:
        """The most confident window (confidence, level, row, col) among (k, row, col) and
        its neighbours one level and one cell away (the linear SVM's peak is coarse)."""
        windows, feats = [], []
        for dk in (-1, 0, 1):
            kk = k + dk
            if not 0 <= kk < len(levels):
                continue
            scale = levels[k].cell_px / levels[kk].cell_px
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    r, c = int(round(row * scale)) + dr, int(round(col * scale)) + dc
                    f = window_features(levels[kk], r, c, template.shape)
                    if f is not None:
                        windows.append((kk, r, c))
                        feats.append(f)
        if not feats:
            return (-np.inf, k, row, col)
        scores = self._confidence(template, np.array(feats), np.zeros(len(feats)))
        i = int(np.argmax(scores))
        return (float(scores[i]), *windows[i])

    def rival_confidence(
        self, levels: list[PyramidLevel], k: int, row: int, col: int, width_cells: int, rival
    ) -> float:
        """``rival``'s confidence on the object box of the window (k, row, col) of a
        template ``width_cells`` wide: its own window, same level and row, same centre."""
        centre = col + self.config.margin_cells + width_cells / 2.0
        rcol = int(round(centre - self.config.margin_cells - rival.width_cells / 2.0))
        if rival.verifier is not None:  # refined like the candidate's own window
            return self.refine(levels, rival, k, row, rcol)[0]
        f = window_features(levels[k], row, rcol, rival.shape)
        if f is None:
            return -np.inf
        return float(rival.weights.ravel() @ f + rival.bias)

    def best(
        self,
        levels: list[PyramidLevel],
        template: PropTemplate,
        rivals: list | tuple = (),
        props: list | None = None,
    ) -> Candidate | None:
        """The most confident window of ``template`` over the pyramid (box regressed).

        The linear SVM's ``proposals`` best windows are re-scored by the
        template's kernel SVM when it has one. With ``rivals`` (other props'
        templates) a window where a rival is more confident is another
        prop's (confidences are comparable across classifiers, Fig. 2): the
        next window is taken; when every window is a rival's, the best is
        returned with ``rival`` set.
        """
        if props is None:
            n = self.config.proposals if template.verifier else 1
            props = self.proposals(levels, template, n)
        if not props:
            return None
        if template.verifier is not None:
            props = [self.refine(levels, template, k, r, c) for _, k, r, c in props]
        feats = np.array([window_features(levels[k], r, c, template.shape) for _, k, r, c in props])
        scores = np.array([p[0] for p in props])
        beaten = None
        for i in np.argsort(-scores):
            _, k, row, col = props[i]
            winner = None
            for rival in rivals:
                if (
                    self.rival_confidence(levels, k, row, col, template.width_cells, rival)
                    > scores[i]
                ):
                    winner = rival.label
                    break
            box = window_box(self.config, template.width_cells, levels[k].cell_px, row, col)
            cand = Candidate(
                template.label, regress_box(template, box, feats[i]), float(scores[i]), winner
            )
            if winner is None:
                return cand
            beaten = beaten or cand
        return beaten

    def candidates(
        self, image: np.ndarray, labels, rivals: list[str] | tuple = ()
    ) -> dict[str, Candidate | None]:
        """Each label's best window in the image, whatever its confidence, competing
        with the ``rivals``' classifiers; its box cut to the image."""
        t0 = time.perf_counter()
        levels = self.pyramid(image)
        templates = [self.template(label) for label in labels]
        props = self.proposals_many(levels, templates, self.config.proposals)
        out = {}
        for label, template in zip(labels, templates, strict=True):
            others = [self.template(r) for r in rivals if r != label]
            n = self.config.proposals if template.verifier else 1
            cand = self.best(levels, template, others, props[label][:n])
            if cand is not None:  # a window may reach past the image edge (border_cells)
                cand = replace(cand, box=np.array(_clip_box(cand.box, image.shape)))
            out[label] = cand
        self.last_seconds = time.perf_counter() - t0
        return out

    def detect(self, frame: CameraFrame, label: str) -> Detection | None:
        """The best detection of ``label`` in the frame, or None ("not found").

        Found: confidence >= ``config.threshold`` and no other known prop's
        classifier more confident on the window.
        """
        cand = self.candidates(frame.image, [label], self.rivals)[label]
        if cand is None or cand.rival is not None or cand.confidence < self.config.threshold:
            return None
        u0, v0, w, h = (float(x) for x in cand.box)  # cut to the image by candidates()
        if w < 1 or h < 1:
            return None
        return Detection(label, (u0, v0, w, h), cand.confidence)


def _clip_box(box: np.ndarray, shape: tuple[int, ...]) -> tuple[float, float, float, float]:
    u0, v0, w, h = box
    u1, v1 = min(u0 + w, shape[1]), min(v0 + h, shape[0])
    u0, v0 = max(u0, 0.0), max(v0, 0.0)
    return float(u0), float(v0), float(u1 - u0), float(v1 - v0)


def _greedy_nms(boxes: np.ndarray, max_iou: float, n: int) -> list[int]:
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
