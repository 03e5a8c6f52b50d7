"""MP4 writing (H.264 via imageio-ffmpeg) and side-by-side frames with text overlays (OpenCV)."""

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
    """Write RGB frames of one size to an MP4 file a browser plays (H.264, yuv420p).

    The encoder is the ffmpeg that the imageio-ffmpeg wheel ships (libx264), fed
    raw frames through a pipe; OpenCV's wheels write only MPEG-4 Part 2 ('mp4v'),
    which browsers do not decode. yuv420p needs even sides, so a frame with an odd
    width or height gets one black column or row (no rescaling). ``+faststart``
    puts the index first, so a browser starts playing before the file has loaded.
    """

    def __init__(self, path: str | Path, fps: float) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self._writer = None  # the generator of imageio_ffmpeg.write_frames
        self._shape: tuple[int, int] | None = None
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        """Append one frame: (H, W, 3) uint8 RGB, the size of the first frame."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"a frame must be (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")
        if self._writer is None:
            import imageio_ffmpeg

            h, w = rgb.shape[:2]
            self._shape = (h, w)
            self._writer = imageio_ffmpeg.write_frames(
                str(self.path),
                (w + w % 2, h + h % 2),
                fps=self.fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=6,
                macro_block_size=1,  # the sides are made even here instead of rescaled
                output_params=["-movflags", "+faststart"],
            )
            self._writer.send(None)  # start ffmpeg
        if rgb.shape[:2] != self._shape:
            raise ValueError(f"frame of size {rgb.shape[:2]} in a video of {self._shape}")
        h, w = self._shape
        if h % 2 or w % 2:
            rgb = np.pad(rgb, ((0, h % 2), (0, w % 2), (0, 0)))
        self._writer.send(np.ascontiguousarray(rgb))
        self.frames += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
