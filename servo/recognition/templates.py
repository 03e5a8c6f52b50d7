"""Per-prop recognition templates and their storage [004 §3.1].

A template is one prop's classifier over a window of cell features
(features.py): the object, ``height_cells`` cells tall and as wide as its
median aspect, plus a margin of one cell of surroundings
(:class:`RecognitionConfig`). It holds the linear SVM's weights, the box
regression that corrects a window's box, and optionally the kernel SVM that
re-scores the linear SVM's best windows (:class:`KernelSvm`). ``to_arrays`` /
``from_arrays`` turn both into flat dicts of arrays for an ``.npz`` cache.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError, ModelError
from servo.recognition.features import N_CHANNELS, PyramidLevel


@dataclass(frozen=True)
class RecognitionConfig:
    """Recognition parameters.

    Attributes:
        height_cells: object height in the classifier's window [cells].
        margin_cells: surroundings around the object in the window [cells].
        border_cells: zero cells around every level's map, so that a window
            may reach past the image edge (its margin, and a truncated
            object's missing part) [cells].
        min_object_px, max_object_px: range of object heights searched [px].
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
