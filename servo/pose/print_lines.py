"""Printed lines on a box's faces, from its texture, as extra model edges.

A box's wire-frame [004 §5.3] holds its 12 geometric edges. Its print
has straight edges too — the border of a colour band, of a label — and the
image search cannot tell them from the box's creases: where a printed band
as dark as the top runs along the top/side crease, the crease shows no step
and the search takes the band's far border a few pixels away instead.
The print is part of the object model the
robot loads (the texture atlas beside the mesh in ``models_mjcf``), so its
long straight step edges can be model edges themselves: 3-D segments on the
face's plane, tracked as the creases are (ViSP's ``.cao`` models list such
lines beside the faces).

:func:`find_print_lines` finds, in one face's texture, the step edges parallel
to the face's sides that run straight for at least ``min_length_m`` with one
polarity in one colour channel, lie at least ``border_m`` from the face's
border (a crease or outline is there) and have no parallel neighbour within
``isolation_m`` (a barcode's bars, a text's strokes would match one another).
:func:`textured_faces` reads the faces and their texture coordinates from
the prop's OBJ mesh; :func:`box_print_lines` maps the lines of every face
into the object frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources

import cv2
import numpy as np

from servo.errors import ModelError


@dataclass(frozen=True)
class PrintLineConfig:
    """What counts as a printed line (:func:`find_print_lines`).

    Attributes:
        min_length_m: shortest straight run [m on the face].
        min_step: least step across the line in one colour channel [0-255
            levels], between the means of ``band_px`` texture pixels either side.
        band_px: texture pixels averaged on either side of a line.
        border_m: lines nearer a face's border are left out [m].
        isolation_m: a line with a parallel step edge this near (overlapping
            it) is left out [m].
        max_gap_px: a run may bridge this many texture pixels below the step...
        min_fill: ...as long as this share of its pixels step (the tops of a
            barcode's bars are no line).
    """

    min_length_m: float = 0.015
    min_step: float = 40.0
    band_px: int = 2
    border_m: float = 0.006
    isolation_m: float = 0.006
    max_gap_px: int = 2
    min_fill: float = 0.8


@dataclass(frozen=True)
class TexturedFace:
    """A planar quad of a mesh with its texture: corners (4, 3) [m, object frame] and their
    texture pixels (4, 2) [px, column and row of the image, row 0 at the top]."""

    corners_obj: np.ndarray
    corners_px: np.ndarray


def _runs(mask: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """[start, end) runs of True in a 1-D bool array, bridging gaps up to ``max_gap``."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return []
    breaks = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]]) + 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def _row_steps(img: np.ndarray, b: int) -> tuple[np.ndarray, np.ndarray]:
    """Row boundaries ys (Y,) of an (H, W, C) image and the step (Y, W, C) across each: the
    mean of the b rows below minus that of the b rows above."""
    h, w, channels = img.shape
    cs = np.cumsum(np.concatenate([np.zeros((1, w, channels)), img]), axis=0)
    ys = np.arange(b, h - b + 1)
    return ys, ((cs[ys + b] - cs[ys]) - (cs[ys] - cs[ys - b])) / b


def _row_lines(img: np.ndarray, px_per_m: float, c: PrintLineConfig) -> list[tuple]:
    """Horizontal step lines of an (H, W, C) float image: (row boundary y, x0, x1, sign,
    channel), the line between texture rows y - 1 and y from column x0 to x1."""
    h = img.shape[0]
    if h < 2 * c.band_px + 1:
        return []
    ys, step = _row_steps(img, c.band_px)
    min_len = c.min_length_m * px_per_m
    border = c.border_m * px_per_m
    found = []
    for ch in range(img.shape[2]):
        s = step[:, :, ch]
        strength = np.abs(s)
        # a row boundary counts where its step is the largest of its neighbours'
        peak = strength.copy()
        peak[1:] = np.where(strength[1:] < strength[:-1], 0.0, peak[1:])
        peak[:-1] = np.where(strength[:-1] <= strength[1:], 0.0, peak[:-1])
        for sign in (1.0, -1.0):
            on = (peak >= c.min_step) & (np.sign(s) == sign)
            for iy in np.flatnonzero(on.sum(axis=1) >= min_len):
                y = int(ys[iy])
                if y < border or y > h - border:
                    continue
                for x0, x1 in _runs(on[iy], c.max_gap_px):
                    if x1 - x0 >= min_len and on[iy, x0:x1].mean() >= c.min_fill:
                        found.append((y, x0, x1, sign, ch))
    return found


def _isolated(lines: list[tuple], strength_rows: np.ndarray, c_px: float) -> list[tuple]:
    """The lines without another step edge parallel to them within c_px rows (overlapping)."""
    keep = []
    for y, x0, x1, sign, ch in lines:
        lo, hi = max(int(y - c_px), 0), min(int(y + c_px) + 1, strength_rows.shape[0])
        near = [r for r in range(lo, hi) if abs(r - y) >= 2]
        if any(strength_rows[r, x0:x1].mean() >= 0.5 for r in near):
            continue
        keep.append((y, x0, x1, sign, ch))
    return keep


def find_print_lines(
    texture: np.ndarray, px_per_m: float, config: PrintLineConfig | None = None
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Straight printed step edges of one face's texture (H, W, 3) uint8.

    Args:
        texture: the face's texture, its rows and columns along the face's sides.
        px_per_m: texture pixels per metre on the face.

    Returns:
        segments as (start, end) pairs of texture pixel coordinates (x, y) (2,).
    """
    c = config or PrintLineConfig()
    img = np.asarray(texture, dtype=float)
    if img.ndim == 2:
        img = img[:, :, None]
    segments = []
    for transposed in (False, True):
        im = img.transpose(1, 0, 2) if transposed else img
        lines = _row_lines(im, px_per_m, c)
        if not lines:
            continue
        # where any channel steps, for the isolation test (rows of boundaries)
        h, w, _ = im.shape
        ys, step = _row_steps(im, c.band_px)
        strong = np.zeros((h + 1, w))
        strong[ys] = np.abs(step).max(axis=2) >= 0.5 * c.min_step
        lines = _isolated(lines, strong, c.isolation_m * px_per_m)
        for y, x0, x1 in _merged(lines):
            p, q = (np.array([x0, y], float), np.array([x1, y], float))
            if transposed:
                p, q = p[::-1], q[::-1]
            segments.append((p, q))
    return segments


def _merged(lines: list[tuple]) -> list[tuple[float, int, int]]:
    """One (row, x0, x1) per line, whichever channels and neighbouring rows (within 1) see
    it: overlapping runs are joined, on the lowest of their rows."""
    merged: list[list] = []
    for y, x0, x1, _, _ in sorted(lines, key=lambda line: (line[0], line[1])):
        for m in merged:
            if abs(m[0] - y) <= 1 and x0 <= m[2] and m[1] <= x1:
                m[1], m[2] = min(m[1], x0), max(m[2], x1)
                break
        else:
            merged.append([y, x0, x1])
    return [tuple(m) for m in merged]


def _obj_quads(text: str, name: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Planar quads of an OBJ mesh's triangles: (vertices (4, 3), texture coords (4, 2))."""
    V, T, tris = [], [], []
    for line in text.splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "v":
            V.append([float(v) for v in parts[1:4]])
        elif parts[0] == "vt":
            T.append([float(v) for v in parts[1:3]])
        elif parts[0] == "f":
            refs = [p.split("/") for p in parts[1:]]
            if len(refs) != 3 or any(len(r) < 2 or not r[1] for r in refs):
                raise ModelError(f"{name}: OBJ face '{line}' needs 3 vertex/texture references")
            tris.append([(int(r[0]) - 1, int(r[1]) - 1) for r in refs])
    V, T = np.array(V, float), np.array(T, float)
    planes: dict[tuple, dict] = {}
    for tri in tris:
        P = V[[v for v, _ in tri]]
        n = np.cross(P[1] - P[0], P[2] - P[0])
        n /= np.linalg.norm(n)
        key = (*np.round(n, 3), round(float(n @ P[0]), 4))
        corners = planes.setdefault(key, {})
        for v, t in tri:
            corners[tuple(np.round(V[v], 6))] = T[t]
    quads = []
    for corners in planes.values():
        if len(corners) != 4:
            continue
        quads.append((np.array(list(corners)), np.array(list(corners.values()))))
    return quads


@cache
def textured_faces(prop: str) -> tuple[tuple[TexturedFace, ...], np.ndarray]:
    """The rectangular faces of a prop's mesh with their texture, and its texture (H, W, 3)
    RGB uint8, from ``models_mjcf/props/<prop>/``."""
    root = resources.files("models_mjcf").joinpath(f"props/{prop}")
    try:
        obj = root.joinpath(f"{prop}.obj").read_text()
        png = root.joinpath(f"{prop}.png").read_bytes()
    except (FileNotFoundError, ModuleNotFoundError) as exc:
        raise ModelError(f"{prop}: mesh or texture not found: {exc}") from exc
    bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ModelError(f"{prop}: texture {prop}.png could not be read")
    atlas = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    h, w = atlas.shape[:2]
    faces = []
    for corners, uv in _obj_quads(obj, prop):
        px = np.column_stack([uv[:, 0] * w, (1.0 - uv[:, 1]) * h])  # OBJ v points up
        faces.append(TexturedFace(corners, px))
    return tuple(faces), atlas


@cache
def box_print_lines(prop: str, config: PrintLineConfig | None = None):
    """Printed lines of a box prop in its object frame: segments (K, 2, 3) [m] and the
    outward normal (K, 3) of the face each lies on (read-only arrays, found once per
    prop and config)."""
    faces, atlas = textured_faces(prop)
    segs, normals = [], []
    for face in faces:
        x0, y0 = np.round(face.corners_px.min(axis=0)).astype(int)
        x1, y1 = np.round(face.corners_px.max(axis=0)).astype(int)
        if x1 - x0 < 4 or y1 - y0 < 4:
            continue
        # the texture pixel -> face point map (affine on a rectangle), from the corners
        A = np.column_stack([face.corners_px, np.ones(4)])
        M, *_ = np.linalg.lstsq(A, face.corners_obj, rcond=None)  # (3, 3): [x y 1] -> X
        px_per_m = 1.0 / max(float(np.linalg.norm(M[0])), 1e-12)
        n = np.cross(M[0], M[1])
        n /= np.linalg.norm(n)
        if n @ face.corners_obj.mean(axis=0) < 0:
            n = -n
        for p, q in find_print_lines(atlas[y0:y1, x0:x1], px_per_m, config):
            ends = np.array([[*(p + (x0, y0)), 1.0], [*(q + (x0, y0)), 1.0]]) @ M
            segs.append(ends)
            normals.append(n)
    segments, normals = np.array(segs).reshape(-1, 2, 3), np.array(normals).reshape(-1, 3)
    segments.setflags(write=False)
    normals.setflags(write=False)
    return segments, normals
