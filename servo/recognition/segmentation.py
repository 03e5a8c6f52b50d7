"""A window tightened onto the object it partly covers, by colour segmentation.

Close up, the detector's windows stop fitting (the object fills a third of
the image, seen from above) and the 2-D tracker's window of attention covers
the part of the object its cues follow; the eigenspace initialiser
[004 §5.2] needs the whole object's box. :func:`tighten_window` grows
the window about its centre, separates the object from what surrounds it
there with OpenCV's GrabCut (colour mixtures of the object, first learnt on
the window, and of the background, first learnt around it in the grown
rectangle; beyond the rectangle all is background), and returns the bounding
box of the foreground region that overlaps the window most.
"""

from __future__ import annotations

import cv2
import numpy as np

from servo.errors import ConfigError

Window = tuple[float, float, float, float]  # (u, v, width, height) [px]


def tightened_rect(window: Window, grow: float, shape: tuple[int, ...]) -> tuple[int, ...]:
    """(u, v, w, h) int: ``window`` grown ``grow`` times about its centre, cut to an image
    of ``shape`` (H, W, ...)."""
    u, v, w, h = window
    cu, cv_ = u + w / 2.0, v + h / 2.0
    u0, v0 = max(int(round(cu - grow * w / 2.0)), 0), max(int(round(cv_ - grow * h / 2.0)), 0)
    u1 = min(int(round(cu + grow * w / 2.0)), shape[1])
    v1 = min(int(round(cv_ + grow * h / 2.0)), shape[0])
    return u0, v0, u1 - u0, v1 - v0


def tighten_window(
    image: np.ndarray, window: Window, grow: float = 3.0, iterations: int = 5, rounds: int = 2
) -> Window | None:
    """The box (u, v, w, h) [px] of the object that ``window`` lies on, or None.

    Args:
        image: (H, W, 3) uint8 RGB.
        window: (u, v, w, h) [px] a window on part of the object (or all of it).
        grow: the search rectangle is the window grown this many times about its
            centre: the object must lie inside it (a window on a third of the object's
            width needs 3).
        iterations: GrabCut's iterations.
        rounds: where the region found reaches the rectangle's edge (the object goes on
            beyond it), the segmentation is run again on the region's box grown 1.5
            times, up to this many runs in all; a region that grows beyond ``grow`` times
            the window's width or height has run into the surroundings and is not taken.

    None when no foreground overlaps the window (nothing to tighten onto).
    """
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ConfigError(
            f"tighten_window: image must be (H, W, 3) uint8, got {image.shape} {image.dtype}"
        )
    if not (np.all(np.isfinite(window)) and window[2] > 0 and window[3] > 0):
        raise ConfigError(f"tighten_window: window must be finite with w, h > 0, got {window}")
    if grow < 1.0:
        raise ConfigError(f"tighten_window: grow must be >= 1, got {grow}")
    found = _segment(image, window, window, tightened_rect(window, grow, image.shape), iterations)
    for _ in range(rounds - 1):  # the object reaches the rectangle's edge: look wider
        if found is None or not _touches(found[1], found[0], image.shape):
            break
        rect = tightened_rect(found[0], 1.5, image.shape)
        wider = _segment(image, window, found[0], rect, iterations)
        if wider is None or not _within(wider[0], window, grow):
            break  # it ran into the surroundings: keep the first
        found = wider
    return None if found is None else found[0]


def _within(box: Window, window: Window, grow: float) -> bool:
    """The box is no wider and no taller than ``grow`` times the window."""
    return box[2] <= grow * window[2] and box[3] <= grow * window[3]


def _touches(rect: tuple[int, ...], box: Window, shape: tuple[int, ...]) -> bool:
    """The box reaches a side of the rectangle that is not the image's."""
    u0, v0, w, h = rect
    bu, bv, bw, bh = box
    return (
        (bu <= u0 and u0 > 0)
        or (bv <= v0 and v0 > 0)
        or (bu + bw >= u0 + w and u0 + w < shape[1])
        or (bv + bh >= v0 + h and v0 + h < shape[0])
    )


def _segment(
    image: np.ndarray, window: Window, seed: Window, rect: tuple[int, ...], iterations: int
) -> tuple[Window, tuple[int, ...]] | None:
    """GrabCut in ``rect`` seeded with the object on ``seed``: the box of the foreground
    region overlapping ``window`` most, and the rectangle; None without one."""
    if rect[2] < 2 or rect[3] < 2:
        return None
    # outside the rectangle background, inside it probably background, on the seed
    # box probably the object: the object's colours are learnt from the seed box
    mask = np.full(image.shape[:2], cv2.GC_BGD, np.uint8)
    u0, v0, rw, rh = rect
    mask[v0 : v0 + rh, u0 : u0 + rw] = cv2.GC_PR_BGD
    su, sv, sw, sh = (int(round(x)) for x in seed)
    mask[max(sv, 0) : sv + sh, max(su, 0) : su + sw] = cv2.GC_PR_FGD
    background, foreground = np.zeros((1, 65)), np.zeros((1, 65))
    bgr = np.ascontiguousarray(image[..., ::-1])
    cv2.grabCut(bgr, mask, None, background, foreground, iterations, cv2.GC_INIT_WITH_MASK)
    object_mask = ((mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(object_mask, connectivity=8)
    u, v, w, h = (int(round(x)) for x in window)
    inside = labels[max(v, 0) : v + h, max(u, 0) : u + w]
    overlap = np.bincount(inside.ravel(), minlength=count)[1:]
    if count < 2 or overlap.max() == 0:
        return None
    x, y, bw, bh, _ = stats[1 + int(np.argmax(overlap))]
    return (float(x), float(y), float(bw), float(bh)), rect


class SegmentationRefiner:
    """The WindowRefiner protocol by :func:`tighten_window` (GrabCut on the frame's colours)."""

    def __init__(self, grow: float = 3.0) -> None:
        if not grow >= 1.0:
            raise ConfigError(f"SegmentationRefiner: grow must be >= 1, got {grow}")
        self.grow = grow

    def refine(self, frame, detection):
        """The detection with the tightened window and its confidence, or None."""
        from servo.interfaces import Detection

        window = tighten_window(frame.image, detection.window, self.grow)
        if window is None:
            return None
        return Detection(detection.label, window, detection.confidence)
