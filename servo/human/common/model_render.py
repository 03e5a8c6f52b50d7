"""The body model rendered by ray casting, and textured from calibrated images [001 §7].

:func:`cast_views` intersects every pixel's ray with the model's capsules
(exact: a capsule is the union of a cylinder segment and two spheres, the
first hit is the nearest of their first hits) and returns per view the
depth map and, per covered pixel, the surface point, its body and its
normal. Only pixels inside the rasterised silhouette (dilated by a pixel)
are cast.

:func:`texture_colours` colours surface points from the images of a
(possibly other) pose — the multi-view texture of [001 §7]: a point,
carried rigidly with its body to the source pose, takes the blend of the
views that see it there (not hidden behind the model in that view's depth
map, facing the camera), weighted by the squared cosine between its normal
and the direction to the camera. :func:`render_textured` puts the two
together, and :func:`psnr` is the luminance PSNR of [001 §10].
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.common.body import BodyModel, rasterise_views

VISIBILITY_TOLERANCE_M = 0.01  # a point this far behind the depth map's surface is hidden


@dataclass
class ViewGeometry:
    """The model seen from one camera.

    Attributes:
        depth: (H, W) depth along the optical axis [m], inf off the model.
        pixels: (P, 2) int (row, column) of the covered pixels.
        points: (P, 3) world surface points [m]; normals (P, 3) unit, world.
        body: (P,) body index of each point.
        local: (P, 3) the points in their body's frame [m]; local_normals (P, 3).
    """

    depth: np.ndarray
    pixels: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    body: np.ndarray
    local: np.ndarray
    local_normals: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        return np.isfinite(self.depth)


def ray_capsule_distance(
    origin: np.ndarray, dirs: np.ndarray, ends: np.ndarray, radius: np.ndarray
) -> np.ndarray:
    """(P,) distance [m] along unit rays ``dirs`` (P, 3) from ``origin`` (3,) to the first hit
    of the capsule paired with each ray (ends (P, 2, 3), radii (P,)); inf where it misses."""
    pa, pb = ends[:, 0], ends[:, 1]
    ba = pb - pa
    oa = origin - pa
    baba = np.einsum("pi,pi->p", ba, ba)
    bard = np.einsum("pi,pi->p", dirs, ba)
    rdoa = np.einsum("pi,pi->p", dirs, oa)
    baoa = np.einsum("pi,pi->p", ba, oa)
    r2 = radius**2
    out = np.full(len(dirs), np.inf)
    # the cylinder between the end discs
    a = baba - bard**2
    b = baba * rdoa - baoa * bard
    c = baba * np.einsum("pi,pi->p", oa, oa) - baoa**2 - r2 * baba
    h = b**2 - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-b - np.sqrt(h)) / a
        y = baoa + t * bard
        side = (h >= 0) & (a > 1e-12) & (y > 0) & (y < baba) & (t > 0)
    out[side] = t[side]
    # the two end spheres
    for centre_offset in (oa, origin - pb):
        bs = np.einsum("pi,pi->p", dirs, centre_offset)
        hs = bs**2 - (np.einsum("pi,pi->p", centre_offset, centre_offset) - r2)
        with np.errstate(invalid="ignore"):
            ts = -bs - np.sqrt(hs)
        hit = (hs >= 0) & (ts > 0)
        out[hit] = np.minimum(out[hit], ts[hit])
    return out


def _capsule_boxes(ends, radius, camera: CameraModel, T_world_cam: np.ndarray) -> np.ndarray:
    """(C, 4) image boxes (col min, col max, row min, row max) [px] containing each capsule;
    capsules reaching behind the camera get the whole image."""
    uv, z, _ = project(ends.reshape(-1, 3), camera, T_world_cam)
    uv, z = uv.reshape(-1, 2, 2), z.reshape(-1, 2)
    front = np.all(z > 0.05, axis=1)
    r_px = np.where(front, radius * camera.fx / np.where(front, z.min(axis=1), 1.0), 0.0) + 2.0
    box = np.column_stack(
        [uv[:, :, 0].min(1) - r_px, uv[:, :, 0].max(1) + r_px,
         uv[:, :, 1].min(1) - r_px, uv[:, :, 1].max(1) + r_px]
    )  # fmt: skip
    box[~front] = [-np.inf, np.inf, -np.inf, np.inf]
    return box


def pixel_rays(camera: CameraModel, T_world_cam: np.ndarray, pixels: np.ndarray):
    """Unit world directions (P, 3) of pixels (P, 2) (row, col), and their optical-axis
    component (P,) (depth = distance x that)."""
    d = camera.back_project(pixels[:, ::-1], 1.0)  # (u, v) = (col, row) at unit depth
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d @ np.asarray(T_world_cam, float)[:3, :3].T, d[:, 2]


def cast_views(
    model: BodyModel, q: np.ndarray, cameras: list[CameraModel], T_world_cams
) -> list[ViewGeometry]:
    """Ray-cast the model at pose q (nq,) in every view."""
    ends, radius = model.capsules_world(q)
    pos, rot = model.forward(q)
    masks = rasterise_views(ends, radius, cameras, T_world_cams)
    out = []
    for cam, T, mask in zip(cameras, T_world_cams, masks, strict=True):
        T = np.asarray(T, float)
        cand = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        pixels = np.argwhere(cand)
        dirs, axial = pixel_rays(cam, T, pixels)
        # only the pairs of a pixel and a capsule whose image box holds it are cast
        box = _capsule_boxes(ends, radius, cam, T)
        pix, cap = np.nonzero(
            (pixels[:, 1, None] >= box[:, 0]) & (pixels[:, 1, None] <= box[:, 1])
            & (pixels[:, 0, None] >= box[:, 2]) & (pixels[:, 0, None] <= box[:, 3])
        )  # fmt: skip
        dist = ray_capsule_distance(T[:3, 3], dirs[pix], ends[cap], radius[cap])
        best = np.full(len(pixels), np.inf)
        np.minimum.at(best, pix, dist)
        first = np.isfinite(dist) & (dist == best[pix])
        nearest = np.zeros(len(pixels), dtype=int)
        nearest[pix[first]] = cap[first]
        hit = np.isfinite(best)
        pixels, dirs, cap, s = pixels[hit], dirs[hit], nearest[hit], best[hit]
        points = T[:3, 3] + s[:, None] * dirs
        pa, pb = ends[cap, 0], ends[cap, 1]
        ba = pb - pa
        u = np.clip(
            np.einsum("pi,pi->p", points - pa, ba)
            / np.maximum(np.einsum("pi,pi->p", ba, ba), 1e-12),
            0.0,
            1.0,
        )
        normals = points - (pa + u[:, None] * ba)
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        body = model.capsule_body[cap]
        local = np.einsum("pji,pj->pi", rot[body], points - pos[body])
        local_n = np.einsum("pji,pj->pi", rot[body], normals)
        depth = np.full((cam.height, cam.width), np.inf)
        depth[pixels[:, 0], pixels[:, 1]] = s * axial[hit]
        out.append(ViewGeometry(depth, pixels, points, normals, body, local, local_n))
    return out


def project(
    points: np.ndarray, camera: CameraModel, T_world_cam: np.ndarray, near: float = 1e-6
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixels (..., 2) (u = column, v = row) [px], depths z (...,) [m] and the mask in_front
    (...,) (z >= near [m]) of world points (..., 3) in a view posed at T_world_cam (4, 4):
    CameraModel.project_masked, whose pixels of points not in front are placeholders."""
    T = np.asarray(T_world_cam, float)
    P = (np.asarray(points) - T[:3, 3]) @ T[:3, :3]
    uv, in_front = camera.project_masked(P.reshape(-1, 3), near)
    return uv.reshape(*P.shape[:-1], 2), P[..., 2], in_front.reshape(P.shape[:-1])


def visible_in(
    points: np.ndarray,
    normals: np.ndarray,
    camera: CameraModel,
    T_world_cam: np.ndarray,
    depth: np.ndarray,
    tolerance_m: float = VISIBILITY_TOLERANCE_M,
):
    """Which points (N, 3) with normals (N, 3) a view sees (the z-buffer test against the
    model's ``depth`` map there, and facing the camera); returns (visible (N,), uv (N, 2),
    cosine between the normal and the direction to the camera (N,))."""
    uv, z, in_front = project(points, camera, T_world_cam)
    col = np.rint(uv[:, 0])
    row = np.rint(uv[:, 1])
    inside = in_front & (col >= 0) & (col < camera.width) & (row >= 0) & (row < camera.height)
    r, c = np.where(inside, row, 0).astype(int), np.where(inside, col, 0).astype(int)
    to_cam = np.asarray(T_world_cam, float)[:3, 3] - points
    cosine = np.einsum("ni,ni->n", normals, to_cam) / np.linalg.norm(to_cam, axis=1)
    vis = inside & (z <= depth[r, c] + tolerance_m) & (cosine > 0.05)
    return vis, uv, cosine


def sample_bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N, C) colours of an (H, W, C) image at sub-pixel positions uv (N, 2) (x, y)."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim == 2:
        img = img[..., None]
    m = cv2.remap(
        img,
        uv[:, 0].astype(np.float32).reshape(-1, 1),
        uv[:, 1].astype(np.float32).reshape(-1, 1),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return m.reshape(len(uv), img.shape[2])


def texture_colours(
    model: BodyModel,
    body: np.ndarray,
    local: np.ndarray,
    local_normals: np.ndarray,
    q_source: np.ndarray,
    images,
    cameras: list[CameraModel],
    T_world_cams,
    geometry_source: list[ViewGeometry],
    exclude: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Colours (N, 3) of surface points (body (N,), local (N, 3), local normals (N, 3)) from
    the ``images`` (V, H, W, 3) taken at pose ``q_source``, whose ray-cast geometry is
    ``geometry_source``; ``exclude``: a view not to take colour from. Returns the colours
    and whether any view saw each point (N,) (unseen points get NaN)."""
    pos, rot = model.forward(q_source)
    X = np.einsum("nij,nj->ni", rot[body], local) + pos[body]
    n = np.einsum("nij,nj->ni", rot[body], local_normals)
    acc = np.zeros((len(X), 3))
    wsum = np.zeros(len(X))
    for k, (cam, T, geo) in enumerate(zip(cameras, T_world_cams, geometry_source, strict=True)):
        if k == exclude:
            continue
        vis, uv, cosine = visible_in(X, n, cam, T, geo.depth)
        if not vis.any():
            continue
        w = cosine[vis] ** 2
        acc[vis] += w[:, None] * sample_bilinear(images[k], uv[vis])
        wsum[vis] += w
    seen = wsum > 0
    colours = np.full((len(X), 3), np.nan)
    colours[seen] = acc[seen] / wsum[seen, None]
    return colours, seen


def render_textured(
    model: BodyModel,
    q: np.ndarray,
    cameras: list[CameraModel],
    T_world_cams,
    q_source: np.ndarray,
    images_source,
    geometry: list[ViewGeometry] | None = None,
    geometry_source: list[ViewGeometry] | None = None,
    leave_view_out: bool = False,
) -> tuple[list[np.ndarray], list[ViewGeometry]]:
    """(H, W, 3) float32 images of the model at pose q textured from ``images_source`` at
    ``q_source`` (black off the model, points no view saw in grey 128); with
    ``leave_view_out`` each view is textured from the other views only. Returns the images
    and the geometry at q."""
    geometry = geometry if geometry is not None else cast_views(model, q, cameras, T_world_cams)
    if geometry_source is None:
        geometry_source = cast_views(model, q_source, cameras, T_world_cams)
    out = []
    for j, (cam, geo) in enumerate(zip(cameras, geometry, strict=True)):
        colours, seen = texture_colours(
            model, geo.body, geo.local, geo.local_normals, q_source, images_source, cameras,
            T_world_cams, geometry_source, exclude=j if leave_view_out else None,
        )  # fmt: skip
        colours[~seen] = 128.0
        img = np.zeros((cam.height, cam.width, 3), np.float32)
        img[geo.pixels[:, 0], geo.pixels[:, 1]] = colours
        out.append(img)
    return out, geometry


def luminance(image: np.ndarray) -> np.ndarray:
    """(H, W) luma (ITU-R BT.601) of an (H, W, 3) RGB image."""
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ConfigError(f"luminance: an (H, W, 3) RGB image expected, got {img.shape}")
    return img @ np.array([0.299, 0.587, 0.114], np.float32)


def psnr(rendered: np.ndarray, target: np.ndarray, region: np.ndarray) -> float:
    """PSNR [dB] of the luminance of two RGB images over the pixels of ``region`` (H, W)."""
    a, b = luminance(rendered), luminance(target)
    if a.shape != b.shape or region.shape != a.shape:
        raise ConfigError(f"psnr: images {a.shape}, {b.shape} and region {region.shape} differ")
    if not region.any():
        raise ConfigError("psnr: empty region")
    mse = float(np.mean((a[region] - b[region]) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)
