"""Bounding edges and coloured surface points [000 §2.1–2.2].

A point on the boundary of one view's silhouette defines a ray through that
camera's centre; its **bounding edge** is the part of the ray whose
projection lies inside every other view's silhouette (the ray clipped to
the visual hull). By the second fundamental property of visual hulls each
bounding edge touches the object at least once, and there — for a
Lambertian object and colour-balanced cameras — the point's colour is the
same in every view that sees it. The **coloured surface point** (CSP) of an
edge is the sample of least colour variance across the views that see it;
its colour is the mean of those views' colours.

Rays are sampled every ``step_m`` between ``near_m`` and ``far_m`` from the
camera. Whether a view sees a sample is judged from the visual hull (the
body's upper bound): from the depth map of the hull's voxel centres in that
view (:func:`hull_depth`), a sample is seen when it lies no more than
``visibility_tolerance_m`` behind the hull's front there — a point behind
the body in that view has the body's far side in between.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.model_render import project


@dataclass(frozen=True)
class CspConfig:
    """Sampling of the boundary and the rays, and the visibility tolerance."""

    boundary_step_px: int = 3
    near_m: float = 1.0
    far_m: float = 6.0
    step_m: float = 0.005
    visibility_tolerance_m: float = 0.03
    min_views: int = 2

    def __post_init__(self) -> None:
        if not (0 < self.near_m < self.far_m and self.step_m > 0 and self.boundary_step_px >= 1):
            raise ConfigError(f"CspConfig: need 0 < near < far, step > 0, got {self}")
        if self.min_views < 2:
            raise ConfigError("CspConfig.min_views must be >= 2 (a colour variance needs two)")


@dataclass
class SurfacePoints:
    """CSPs: positions (N, 3) [m], mean colours (N, 3) RGB, colour variance (N,), the view
    whose silhouette boundary gave each (N,), which views saw it (N, V) bool, and the index
    of its boundary sample along that view's outline (N,) (neighbours along the outline
    have consecutive indices; None when unknown)."""

    points: np.ndarray
    colours: np.ndarray
    variance: np.ndarray
    source_view: np.ndarray
    seen: np.ndarray
    boundary_index: np.ndarray | None = None

    def subset(self, keep: np.ndarray) -> SurfacePoints:
        """The CSPs selected by a boolean mask or an index array."""
        b = None if self.boundary_index is None else self.boundary_index[keep]
        return SurfacePoints(
            self.points[keep], self.colours[keep], self.variance[keep], self.source_view[keep],
            self.seen[keep], b,
        )  # fmt: skip

    @property
    def n_views(self) -> np.ndarray:
        """(N,) how many views saw each CSP."""
        return self.seen.sum(axis=1)


def project_pixels(P: np.ndarray, cam: CameraModel, T_world_cam: np.ndarray):
    """Rounded pixels (u, v) int, depth z and in-image mask of world points P (..., 3)."""
    uv, z, in_front = project(P, cam, T_world_cam, near=1e-9)
    u, v = np.rint(uv[..., 0]), np.rint(uv[..., 1])
    inside = in_front & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
    return np.where(inside, u, 0).astype(np.intp), np.where(inside, v, 0).astype(np.intp), z, inside


def hull_depth(points_world: np.ndarray, cam: CameraModel, T_world_cam: np.ndarray) -> np.ndarray:
    """(H, W) depth [m] of the nearest of ``points_world`` (N, 3) per pixel (inf where none)."""
    u, v, z, ok = project_pixels(points_world, cam, T_world_cam)
    depth = np.full(cam.height * cam.width, np.inf)
    np.minimum.at(depth, v[ok] * cam.width + u[ok], z[ok])
    return depth.reshape(cam.height, cam.width)


def boundary_pixels(silhouette: np.ndarray, step_px: int) -> np.ndarray:
    """(M, 2) pixels (u, v) on the outer boundaries of a silhouette, every ``step_px``."""
    contours, _ = cv2.findContours(
        np.asarray(silhouette, np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
    )
    if not contours:
        return np.zeros((0, 2), dtype=int)
    return np.vstack([c[::step_px, 0, :] for c in contours])


def colored_surface_points(
    images: list[np.ndarray],
    silhouettes: list[np.ndarray],
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    hull_points: np.ndarray | None = None,
    config: CspConfig | None = None,
) -> SurfacePoints:
    """The CSPs of every view's silhouette boundary (see the module docstring).

    images: (H, W, 3) uint8 RGB per view; silhouettes: (H, W) bool per view;
    hull_points: (K, 3) points of the visual hull (e.g. carve(...).points())
    for the visibility test; None: every view that has the sample in its
    image and silhouette is taken to see it (no occlusion reasoning).
    """
    c = config or CspConfig()
    V = len(cameras)
    if not (len(images) == len(silhouettes) == len(T_world_cams) == V) or V < 2:
        raise ConfigError("colored_surface_points: as many images, silhouettes, poses as cameras")
    sils = [np.asarray(s, dtype=bool) for s in silhouettes]
    imgs = [np.asarray(im, dtype=np.float32) for im in images]
    poses = [np.asarray(T, dtype=float) for T in T_world_cams]
    depth = (
        [hull_depth(hull_points, cam, T) for cam, T in zip(cameras, poses, strict=True)]
        if hull_points is not None and len(hull_points)
        else None
    )
    ts = np.arange(c.near_m, c.far_m, c.step_m)  # (S,) distances along the ray
    out = {"points": [], "colours": [], "variance": [], "source": [], "seen": [], "index": []}
    for i, (cam, T) in enumerate(zip(cameras, poses, strict=True)):
        px = boundary_pixels(sils[i], c.boundary_step_px)
        if len(px) == 0:
            continue
        d = cam.back_project(px, 1.0)  # the pixels' rays at unit depth, camera frame
        d = d / np.linalg.norm(d, axis=1, keepdims=True) @ T[:3, :3].T  # world directions
        X = T[:3, 3] + ts[None, :, None] * d[:, None, :]  # (M, S, 3) samples
        on_edge = np.ones(X.shape[:2], dtype=bool)
        for j, (cam_j, T_j) in enumerate(zip(cameras, poses, strict=True)):
            if j == i:
                continue
            u, v, _, ok = project_pixels(X, cam_j, T_j)
            on_edge &= ok & sils[j][v, u]
        # colours and visibility of the edge samples in every view
        colours = np.zeros(X.shape[:2] + (V, 3), np.float32)
        seen = np.zeros(X.shape[:2] + (V,), dtype=bool)
        for j, (cam_j, T_j) in enumerate(zip(cameras, poses, strict=True)):
            u, v, z, ok = project_pixels(X, cam_j, T_j)
            vis = ok & on_edge
            if depth is not None:
                vis &= z <= depth[j][v, u] + c.visibility_tolerance_m
            colours[..., j, :] = imgs[j][v, u]
            seen[..., j] = vis
        n = seen.sum(axis=-1)
        mean = (colours * seen[..., None]).sum(axis=-2) / np.maximum(n, 1)[..., None]
        var = (((colours - mean[..., None, :]) ** 2).sum(-1) * seen).sum(-1) / np.maximum(n, 1)
        var = np.where(on_edge & (n >= c.min_views), var, np.inf)
        best = np.argmin(var, axis=1)
        rows = np.arange(len(px))
        found = np.isfinite(var[rows, best])
        out["points"].append(X[rows, best][found])
        out["colours"].append(mean[rows, best][found])
        out["variance"].append(var[rows, best][found])
        out["source"].append(np.full(found.sum(), i))
        out["seen"].append(seen[rows, best][found])
        out["index"].append(rows[found])
    if not out["points"]:
        z3 = np.zeros((0, 3))
        return SurfacePoints(
            z3, z3, np.zeros(0), np.zeros(0, int), np.zeros((0, V), bool), np.zeros(0, int)
        )
    return SurfacePoints(
        np.vstack(out["points"]),
        np.vstack(out["colours"]),
        np.concatenate(out["variance"]),
        np.concatenate(out["source"]),
        np.vstack(out["seen"]),
        np.concatenate(out["index"]),
    )
