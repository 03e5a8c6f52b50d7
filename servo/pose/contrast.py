"""Contrast memory: the edge contrast last matched at each place on a model.

A moving-edges site keeps to the contrast it tracks: the edge tracker remembers, per
place on the model, the colour step (per channel, across the edge) it last matched
there, and passes over edges of the opposite polarity at that place
(``EdgeTrackerConfig.keep_polarity``) [004 §5.3].
"""

from __future__ import annotations

import math

import numpy as np

from servo.errors import ConfigError
from servo.pose.nodes import Nodes

CONTRAST_CELL_M = 0.005  # side of the cells of the model that are places [m]


class ContrastMemory:
    """The edge contrast (C,) last matched at each place on a model: a node's place is its
    edge and the CONTRAST_CELL_M cell of its model point.

    view_relative: for a model whose turn about its z axis the image cannot show
    (``Wireframe.spin_free``), a place is measured from the camera's side instead:
    its arc along the rim from the camera's azimuth about the axis, and its height.
    The estimated spin is arbitrary there (the fit's damping holds it, rounding moves
    it), so places fixed on the model would be fixed nowhere in particular; from the
    camera's side the far half of a lid's rim is always the far half.
    """

    def __init__(self, view_relative: bool = False) -> None:
        self._rows: dict[int, int] = {}
        self._values = np.zeros((0, 0))
        self.view_relative = view_relative

    def _codes(self, nodes: Nodes, camera_obj: np.ndarray | None = None) -> list[int]:
        """Place codes of the nodes; camera_obj (3,) [m]: the camera centre in the object
        frame (needed when view_relative)."""
        p = nodes.points_obj
        if self.view_relative:
            if camera_obj is None:
                raise ConfigError("ContrastMemory(view_relative=True) needs the camera position")
            azimuth = np.arctan2(p[:, 1], p[:, 0]) - math.atan2(camera_obj[1], camera_obj[0])
            arc = np.mod(azimuth, 2 * np.pi) * np.hypot(p[:, 0], p[:, 1])
            p = np.column_stack([arc, np.zeros(len(p)), p[:, 2]])
        cells = np.floor(p / CONTRAST_CELL_M).astype(np.int64) + 4096
        cells = np.clip(cells, 0, 8191)  # 8192 cells of 5 mm: 41 m, more than any prop
        codes = (nodes.edge_id.astype(np.int64) * 8192 + cells[:, 0]) * 8192 + cells[:, 1]
        return (codes * 8192 + cells[:, 2]).tolist()

    def recall(
        self, nodes: Nodes, channels: int, camera_obj: np.ndarray | None = None
    ) -> np.ndarray:
        """(N, C) the contrast remembered at each node's place (NaN rows: none)."""
        out = np.full((len(nodes.pixels), channels), np.nan)
        if self._values.shape[1] != channels:
            return out
        rows = np.array([self._rows.get(c, -1) for c in self._codes(nodes, camera_obj)], dtype=int)
        known = rows >= 0
        out[known] = self._values[rows[known]]
        return out

    def store(
        self,
        nodes: Nodes,
        which: np.ndarray,
        contrast: np.ndarray,
        camera_obj: np.ndarray | None = None,
    ) -> None:
        """Remember ``contrast`` (M, C) at the places of nodes[which] (M indices)."""
        if len(which) == 0:
            return
        if self._values.shape[1] != contrast.shape[1]:
            self._rows, self._values = {}, np.zeros((0, contrast.shape[1]))
        codes = self._codes(nodes, camera_obj)
        rows = [self._rows.setdefault(codes[i], len(self._rows)) for i in which.tolist()]
        if len(self._rows) > len(self._values):
            grown = np.zeros((max(len(self._rows), 2 * len(self._values)), contrast.shape[1]))
            grown[: len(self._values)] = self._values
            self._values = grown
        self._values[rows] = contrast
