"""Visual hull by voxel carving (shape from silhouette, [000 §2]).

A voxel survives when it projects into the silhouette in every view: the
intersection of the silhouette cones, so a voxel outside a camera's image is
outside its cone (``unseen="keep"`` gives such a view no say instead, for
rigs whose cameras do not all see the whole capture volume). The views are
taken in turn and only the surviving voxels are projected into the next one,
so the cost falls with every view. The pixel test is one of:

* ``centre`` (default): the voxel's centre projects into the silhouette, up
  to the pixel grid: its rounded projection lies within CENTRE_TOLERANCE_PX
  (1 px: the rounding moves it up to 0.71 px, and the rendered outline is
  quantised to whole pixels) of a silhouette pixel — the hull of the voxel
  centres; a limb thinner than a voxel can fall between them;
* ``dilate``: the same within the voxel's projected half-diagonal more (a
  distance transform of the silhouette per view, the radius per voxel from
  its depth) — conservative: a voxel that overlaps the silhouette's cone is
  never carved, at the price of a thicker hull;
* ``corners``: any of the voxel's 8 corners in the silhouette (8 projections
  per voxel, between the two).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel

PIXEL_TESTS = ("centre", "dilate", "corners")
CENTRE_TOLERANCE_PX = 1.0  # rounding (0.71 px) and the silhouette pixels edges


@dataclass(frozen=True)
class VoxelGrid:
    """An axis-aligned grid of ``shape`` voxels between ``lower_m`` and ``upper_m`` (world, m)."""

    lower_m: tuple[float, float, float]
    upper_m: tuple[float, float, float]
    shape: tuple[int, int, int]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lower_m, float), np.asarray(self.upper_m, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            raise ConfigError(f"VoxelGrid: need lower < upper (3 each), got {lo}, {hi}")
        if len(self.shape) != 3 or min(self.shape) < 1:
            raise ConfigError(f"VoxelGrid.shape must be 3 positive counts, got {self.shape}")

    @classmethod
    def cube(cls, lower_m, upper_m, n: int) -> VoxelGrid:
        """n voxels along the longest side, cubic voxels."""
        lo, hi = np.asarray(lower_m, float), np.asarray(upper_m, float)
        size = float(np.max(hi - lo)) / n
        shape = tuple(int(v) for v in np.maximum(np.round((hi - lo) / size), 1))
        return cls(tuple(lo), tuple(lo + size * np.array(shape)), shape)

    @property
    def voxel_size_m(self) -> np.ndarray:
        return (np.asarray(self.upper_m) - np.asarray(self.lower_m)) / np.asarray(self.shape)

    @property
    def voxel_volume_m3(self) -> float:
        return float(np.prod(self.voxel_size_m))

    def centres(self, flat_index: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) float32 voxel centres [m] of the flat indices (all voxels when None)."""
        nx, ny, nz = self.shape
        if flat_index is None:
            flat_index = np.arange(nx * ny * nz)
        i, j, k = np.unravel_index(flat_index, self.shape)
        ijk = np.column_stack([i, j, k]).astype(np.float32) + 0.5
        return np.asarray(self.lower_m, np.float32) + ijk * self.voxel_size_m.astype(np.float32)


@dataclass
class VisualHull:
    """Carving result: the grid, the surviving voxels' flat indices, and timings."""

    grid: VoxelGrid
    occupied: np.ndarray  # (M,) int flat indices into the grid
    seconds: float = 0.0

    @property
    def volume_m3(self) -> float:
        return len(self.occupied) * self.grid.voxel_volume_m3

    def mask(self) -> np.ndarray:
        """(nx, ny, nz) bool occupancy."""
        m = np.zeros(int(np.prod(self.grid.shape)), dtype=bool)
        m[self.occupied] = True
        return m.reshape(self.grid.shape)

    def points(self) -> np.ndarray:
        """(M, 3) centres of the occupied voxels [m]."""
        return self.grid.centres(self.occupied)


def _check_views(silhouettes, cameras, T_world_cams) -> None:
    if not (len(silhouettes) == len(cameras) == len(T_world_cams)) or not silhouettes:
        raise ConfigError(
            "carve: silhouettes, cameras and poses must be equally many and not empty, got "
            f"{len(silhouettes)}, {len(cameras)}, {len(T_world_cams)}"
        )
    for k, (s, cam) in enumerate(zip(silhouettes, cameras, strict=True)):
        if np.asarray(s).shape != (cam.height, cam.width):
            raise ConfigError(
                f"carve: silhouette {k} has shape {np.asarray(s).shape}, its camera is "
                f"{cam.height}x{cam.width}"
            )


def _project(P: np.ndarray, R: np.ndarray, t: np.ndarray, cam: CameraModel):
    """Pixel columns, rows (rounded) and depths of world points P (N, 3) float32."""
    Pc = P @ R.T + t
    z = Pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = cam.fx * Pc[:, 0] / z + cam.cx
        v = cam.fy * Pc[:, 1] / z + cam.cy
    return np.rint(u), np.rint(v), z


@dataclass
class _View:
    R: np.ndarray  # (3, 3) float32 world -> camera
    t: np.ndarray  # (3,) float32
    cam: CameraModel
    mask: np.ndarray  # (H, W) bool silhouette
    distance: np.ndarray  # (H, W) float32: pixels to the nearest silhouette pixel (0 inside)

    @classmethod
    def of(cls, sil, cam: CameraModel, T_world_cam: np.ndarray) -> _View:
        T = np.asarray(T_world_cam, float)
        mask = np.asarray(sil, dtype=bool)
        outside = (~mask).astype(np.uint8)
        distance = cv2.distanceTransform(outside, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        return cls(
            T[:3, :3].T.astype(np.float32),
            (-T[:3, :3].T @ T[:3, 3]).astype(np.float32),
            cam,
            mask,
            distance,
        )

    def keep(self, P: np.ndarray, radius_m: float, keep_unseen: bool = False) -> np.ndarray:
        """(N,) bool: the points P (N, 3) pass (or are unseen): the rounded projection is
        within the projection of a sphere of ``radius_m`` about the point, plus
        CENTRE_TOLERANCE_PX for the rounding, of a silhouette pixel."""
        u, v, z = _project(P, self.R, self.t, self.cam)
        cam = self.cam
        inside = (z > 0) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
        keep = ~inside if keep_unseen else np.zeros(len(P), dtype=bool)
        ui, vi = u[inside].astype(np.intp), v[inside].astype(np.intp)
        r_px = CENTRE_TOLERANCE_PX
        if radius_m > 0:
            zi = np.maximum(z[inside] - radius_m, 1e-3)
            r_px = r_px + radius_m * max(cam.fx, cam.fy) / zi
        keep[inside] = self.distance[vi, ui] <= r_px
        return keep


def _carve_points(P, index, views, radius_m, keep_unseen):
    for view in views:
        if len(index) == 0:
            break
        keep = view.keep(P, radius_m, keep_unseen)
        P, index = P[keep], index[keep]
    return P, index


def carve(
    grid: VoxelGrid,
    silhouettes: list,
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    test: str = "centre",
    coarse_factor: int | None = None,
    unseen: str = "carve",
) -> VisualHull:
    """The visual hull on ``grid`` of bool silhouettes (H, W) seen by calibrated cameras.

    T_world_cams: OpenCV camera poses (4, 4) in the grid's (world) frame.
    coarse_factor: carve first a grid ``coarse_factor`` times coarser with a
    test that keeps every coarse voxel one of whose fine voxels could pass
    (its centre's distance to the silhouette within its projected
    half-diagonal), then test only the fine voxels of the survivors: the same
    hull, far fewer projections. None: 4 where the grid divides by 4 and has
    at least 32 voxels a side, else 1 (no coarse pass).
    unseen: "carve" (a voxel outside a view's image is outside its cone) or
    "keep" (that view has no say).
    """
    import time

    if test not in PIXEL_TESTS:
        raise ConfigError(f"carve: unknown pixel test '{test}'; tests: {', '.join(PIXEL_TESTS)}")
    _check_views(silhouettes, cameras, T_world_cams)
    if unseen not in ("carve", "keep"):
        raise ConfigError(f"carve: unseen must be 'carve' or 'keep', got '{unseen}'")
    keep_unseen = unseen == "keep"
    t0 = time.perf_counter()
    views = [_View.of(s, c, T) for s, c, T in zip(silhouettes, cameras, T_world_cams, strict=True)]
    shape = np.array(grid.shape)
    if coarse_factor is None:
        coarse_factor = 4 if np.all(shape % 4 == 0) and shape.min() >= 32 else 1
    if coarse_factor < 1 or np.any(shape % coarse_factor):
        raise ConfigError(f"carve: coarse_factor {coarse_factor} must divide the grid {grid.shape}")
    half_diag = 0.5 * float(np.linalg.norm(grid.voxel_size_m))
    if coarse_factor > 1:
        coarse = VoxelGrid(
            grid.lower_m, grid.upper_m, tuple(int(v) for v in shape // coarse_factor)
        )
        ci = np.arange(int(np.prod(coarse.shape)))
        reach = 0.5 * float(np.linalg.norm(coarse.voxel_size_m))
        _, ci = _carve_points(coarse.centres(ci), ci, views, reach + half_diag, keep_unseen)
        # the fine voxels of the surviving coarse ones
        c3 = np.column_stack(np.unravel_index(ci, coarse.shape)) * coarse_factor
        sub = np.array(np.meshgrid(*[np.arange(coarse_factor)] * 3, indexing="ij")).reshape(3, -1).T
        fine = (c3[:, None, :] + sub[None]).reshape(-1, 3)
        index = np.ravel_multi_index(fine.T, grid.shape)
    else:
        index = np.arange(int(np.prod(grid.shape)))
    P = grid.centres(index)
    if test == "corners":
        offsets = (
            np.array(np.meshgrid([-0.5, 0.5], [-0.5, 0.5], [-0.5, 0.5])).reshape(3, -1).T
            * grid.voxel_size_m
        ).astype(np.float32)
        for view in views:
            if len(index) == 0:
                break
            keep = np.zeros(len(P), dtype=bool)
            for o in offsets:
                keep |= view.keep(P + o, 0.0, keep_unseen)
            P, index = P[keep], index[keep]
    else:
        radius = half_diag if test == "dilate" else 0.0
        _, index = _carve_points(P, index, views, radius, keep_unseen)
    return VisualHull(grid, np.sort(index), time.perf_counter() - t0)
