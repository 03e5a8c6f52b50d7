"""OTB-format tracking sequences and the OTB scores [Wu, Lim & Yang 2013].

An OTB folder holds ``img/`` (the frames, JPEG, in name order) and
``groundtruth_rect.txt`` (one box per frame, ``x,y,w,h`` in 1-based pixels,
separated by commas, tabs or spaces). :func:`load_otb` reads one as an
:class:`OtbSequence` with 0-based boxes, optionally resized to a width.

The scores compare a tracker's boxes with the ground truth per frame: the
overlap (intersection over union) and the centre error [px]. The success curve
is the share of frames whose overlap exceeds each threshold in [0, 1], its area
(AUC) the OTB ranking figure; the precision curve the share of frames whose
centre error is within each threshold in [0, 50] px, read at 20 px. A frame a
tracker gives no box for (NaN) counts as a miss.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from servo.errors import ConfigError, ServoError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")
OVERLAP_THRESHOLDS = np.linspace(0.0, 1.0, 21)
ERROR_THRESHOLDS_PX = np.arange(0, 51, dtype=float)
SUCCESS_OVERLAP = 0.5  # the share of frames above it is "success" in the tables
PRECISION_PX = 20.0  # the precision curve is read at this error


class OtbFormatError(ServoError, ValueError):
    """An OTB folder whose frames or ground truth do not read as the format says."""


@dataclass(frozen=True)
class OtbSequence:
    """A tracking sequence: ``frames`` (N, H, W, 3) uint8 RGB and ``boxes`` (N, 4)
    ``(u0, v0, w, h)`` [px, 0-based] of the target; ``scale`` the resize applied."""

    name: str
    frames: np.ndarray
    boxes: np.ndarray
    scale: float

    @property
    def centres(self) -> np.ndarray:
        """(N, 2) [px] the boxes' centres."""
        return self.boxes[:, :2] + self.boxes[:, 2:] / 2


def read_boxes(path: str | Path) -> np.ndarray:
    """(N, 4) boxes ``x, y, w, h`` of a ground-truth file as written (1-based)."""
    path = Path(path)
    if not path.is_file():
        raise OtbFormatError(f"no ground truth '{path}'")
    rows = []
    for k, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        values = [v for v in re.split(r"[,\s]+", line.strip()) if v]
        try:
            row = [float(v) for v in values]
        except ValueError as exc:
            raise OtbFormatError(f"{path}:{k}: not numbers: {line!r}") from exc
        if len(row) != 4:
            raise OtbFormatError(f"{path}:{k}: expected x,y,w,h, got {len(row)} values")
        rows.append(row)
    if not rows:
        raise OtbFormatError(f"{path}: no boxes")
    return np.array(rows)


def load_otb(folder: str | Path, width: int | None = None, max_frames: int | None = None):
    """The OTB sequence in ``folder``, resized to ``width`` px wide (None: as recorded),
    its first ``max_frames`` frames (None: all)."""
    folder = Path(folder)
    images = folder / "img"
    if not images.is_dir():
        raise OtbFormatError(f"'{folder}' is not an OTB folder: no img/ in it")
    files = sorted(p for p in images.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    gt = read_boxes(folder / "groundtruth_rect.txt")
    if len(files) < len(gt):
        raise OtbFormatError(f"{folder}: {len(gt)} boxes but {len(files)} frames")
    n = len(gt) if max_frames is None else min(len(gt), max_frames)
    files, gt = files[:n], gt[:n]
    first = cv2.imread(str(files[0]))
    if first is None:
        raise OtbFormatError(f"cannot read the frame '{files[0]}'")
    h, w = first.shape[:2]
    scale = 1.0 if width is None else width / w
    size = (w, h) if width is None else (width, round(h * scale))
    frames = np.empty((n, size[1], size[0], 3), np.uint8)
    for k, path in enumerate(files):
        bgr = first if k == 0 else cv2.imread(str(path))
        if bgr is None:
            raise OtbFormatError(f"cannot read the frame '{path}'")
        if bgr.shape[:2] != (h, w):
            raise OtbFormatError(f"'{path}' is {bgr.shape[1]}x{bgr.shape[0]}, not {w}x{h}")
        if width is not None:
            bgr = cv2.resize(bgr, size, interpolation=cv2.INTER_AREA)
        frames[k] = bgr[..., ::-1]
    boxes = np.column_stack([gt[:, :2] - 1.0, gt[:, 2:]]) * scale  # 1-based -> 0-based
    return OtbSequence(folder.name, frames, boxes, scale)


def _boxes(name: str, b) -> np.ndarray:
    b = np.asarray(b, dtype=float)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ConfigError(f"{name}: expected boxes (N, 4) (u0, v0, w, h), got {b.shape}")
    return b


def overlaps(boxes, truth) -> np.ndarray:
    """(N,) intersection over union of ``boxes`` (N, 4) with ``truth`` (N, 4); 0 where a
    box is NaN (no answer)."""
    a, b = _boxes("boxes", boxes), _boxes("truth", truth)
    if len(a) != len(b):
        raise ConfigError(f"overlaps: {len(a)} boxes against {len(b)} ground-truth boxes")
    lo = np.maximum(a[:, :2], b[:, :2])
    hi = np.minimum(a[:, :2] + a[:, 2:], b[:, :2] + b[:, 2:])
    inter = np.prod(np.clip(hi - lo, 0.0, None), axis=1)
    union = np.prod(a[:, 2:], axis=1) + np.prod(b[:, 2:], axis=1) - inter
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return np.where(np.isfinite(iou), iou, 0.0)


def centre_errors(boxes, truth) -> np.ndarray:
    """(N,) distance [px] of the boxes' centres from the truth's; inf where a box is NaN."""
    a, b = _boxes("boxes", boxes), _boxes("truth", truth)
    err = np.linalg.norm((a[:, :2] + a[:, 2:] / 2) - (b[:, :2] + b[:, 2:] / 2), axis=1)
    return np.where(np.isfinite(err), err, np.inf)


def success_curve(iou: np.ndarray) -> np.ndarray:
    """The share of frames with overlap > t, for t in OVERLAP_THRESHOLDS."""
    return (np.asarray(iou)[None, :] > OVERLAP_THRESHOLDS[:, None]).mean(axis=1)


def precision_curve(errors_px: np.ndarray) -> np.ndarray:
    """The share of frames with centre error <= t, for t in ERROR_THRESHOLDS_PX."""
    return (np.asarray(errors_px)[None, :] <= ERROR_THRESHOLDS_PX[:, None]).mean(axis=1)


def otb_scores(boxes, truth) -> dict:
    """The figures of one run: ``success`` (share of frames with overlap >
    SUCCESS_OVERLAP), ``auc`` (the success curve's mean), ``precision`` (share within
    PRECISION_PX) and the two curves."""
    iou, err = overlaps(boxes, truth), centre_errors(boxes, truth)
    succ, prec = success_curve(iou), precision_curve(err)
    return {
        "success": float((iou > SUCCESS_OVERLAP).mean()),
        "auc": float(succ.mean()),
        "precision": float((err <= PRECISION_PX).mean()),
        "success_curve": succ,
        "precision_curve": prec,
        "overlap": iou,
        "centre_error_px": err,
    }
