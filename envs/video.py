"""MP4 writing and side-by-side frames with text overlays (OpenCV)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def label(image: np.ndarray, lines: list[str], origin=(6, 16)) -> np.ndarray:
    """Copy of an RGB image with text lines drawn on a dark band (top left)."""
    out = image.copy()
    x, y = origin
    for i, text in enumerate(lines):
        yy = y + 16 * i
        (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.45, 1)
        cv2.rectangle(out, (x - 3, yy - h - 3), (x + w + 3, yy + 4), (0, 0, 0), -1)
        cv2.putText(
            out, text, (x, yy), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
        )
    return out


def side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Both RGB images at the right one's height, left one first."""
    h = right.shape[0]
    if left.shape[0] != h:
        w = int(round(left.shape[1] * h / left.shape[0]))
        left = cv2.resize(left, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.hstack([left, right])


class Mp4Writer:
    """Write RGB frames of one size to an MP4 file (mp4v codec)."""

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self._writer: cv2.VideoWriter | None = None
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        if self._writer is None:
            h, w = rgb.shape[:2]
            fourcc = cv2.VideoWriter_fourcc(*"mp4v")
            self._writer = cv2.VideoWriter(str(self.path), fourcc, self.fps, (w, h))
            if not self._writer.isOpened():
                raise RuntimeError(f"could not open video writer for {self.path}")
        self._writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
