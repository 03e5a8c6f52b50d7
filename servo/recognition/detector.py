"""View-based recognition with one linear SVM per prop, searched over a scale pyramid
[004 §3.1], [004 Fig. 2].

Each prop's classifier (templates.py) sees a window of cell features
(features.py). Detection slides every classifier over every level of the
feature pyramid; the linear scores of every window of a level, for all props
at once, are one matrix product (scoring.TemplateBank), so the search is
exhaustive yet cheap.

The confidence of a window is the SVM's decision value w.x + b: the distance
to the hyperplane divided by the margin 1 / |w|, comparable across
classifiers [004 Fig. 2]: > 1 a positive beyond the margin, below 1 uncertain.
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

from servo.errors import ModelError
from servo.interfaces import CameraFrame, Detection
from servo.objects import object_models
from servo.recognition.features import PyramidLevel, feature_pyramid
from servo.recognition.scoring import TemplateBank, clip_box, greedy_nms, regress_box
from servo.recognition.templates import (
    PropTemplate,
    RecognitionConfig,
    window_box,
    window_features,
)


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
                for i in greedy_nms(boxes, 0.3, n)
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
        prop's (confidences are comparable across classifiers, [004 Fig. 2]): the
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
                cand = replace(cand, box=np.array(clip_box(cand.box, image.shape)))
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
