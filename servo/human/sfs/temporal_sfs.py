"""Shape from silhouette across time for a rigid body [000 §2.3], [000 eqs. 1–4].

The 6-DOF motion (R, t) of a rigid object between two frames is found by
aligning each frame's coloured surface points with the other frame's
silhouette and colour images: a CSP moved by the motion and projected into
a view that saw it costs its colour difference there when it falls inside
that view's silhouette [000 eq. 1], and ``distance_weight`` times its distance
to the silhouette [px] when it falls outside [000 eq. 2]; the errors are
summed over the views [000 eq. 3] and over both directions — frame 0's CSPs
into frame 1 by (R, t), frame 1's into frame 0 by its inverse [000 eq. 4] — and
minimised by Levenberg-Marquardt (scipy's least squares, a soft-L1 loss
against the occasional CSP seen at a grazing angle). Images and distance
maps are sampled bilinearly so that the residuals change smoothly with the
motion.

:func:`refined_hull` then carves one hull from the silhouettes of all
frames, each view moved by the inverse of its frame's motion (the object's
frame): more views of a rigid body, a tighter hull [000 Figs. 2–3].
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, so3_log, transform
from servo.human.common.hull import VisualHull, VoxelGrid, carve
from servo.human.sfs.csp import SurfacePoints


@dataclass(frozen=True)
class AlignConfig:
    """distance_weight: grey levels per pixel of distance outside a silhouette ([000 eq. 2]'s
    weighing constant); loss_scale: grey levels where the soft-L1 loss turns linear;
    silhouettes_first: fit the silhouette term alone first (its basin is wide), then
    both terms from there."""

    distance_weight: float = 10.0
    loss_scale: float = 20.0
    max_evaluations: int = 200
    silhouettes_first: bool = True

    def __post_init__(self) -> None:
        if self.distance_weight <= 0 or self.loss_scale <= 0 or self.max_evaluations < 10:
            raise ConfigError(f"AlignConfig: weights > 0 and >= 10 evaluations, got {self}")


def _bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """image (H, W[, C]) sampled at float pixels (u, v) (N,), clamped to the border."""
    H, W = image.shape[:2]
    u = np.clip(u, 0, W - 1.001)
    v = np.clip(v, 0, H - 1.001)
    u0, v0 = np.floor(u).astype(np.intp), np.floor(v).astype(np.intp)
    a, b = u - u0, v - v0
    if image.ndim == 3:
        a, b = a[:, None], b[:, None]
    return (
        image[v0, u0] * (1 - a) * (1 - b)
        + image[v0, u0 + 1] * a * (1 - b)
        + image[v0 + 1, u0] * (1 - a) * b
        + image[v0 + 1, u0 + 1] * a * b
    )


class FrameViews:
    """One frame's views: images (float), silhouettes, their distance maps (built once,
    sampled by every evaluation of a motion). Views of one size are also stacked, so that
    all (point, view) pairs are sampled at once."""

    def __init__(self, images, silhouettes, cameras, poses) -> None:
        self.images = [np.asarray(im, np.float32) for im in images]
        self.sils = [np.asarray(s, bool) for s in silhouettes]
        self.dist = [
            cv2.distanceTransform((~s).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            for s in self.sils
        ]
        self.cameras = cameras
        self.T_cam_world = [np.linalg.inv(np.asarray(T, float)) for T in poses]
        shapes = {im.shape[:2] for im in self.images} | {(c.height, c.width) for c in cameras}
        self._stacked = len(shapes) == 1 and all(im.ndim == 3 for im in self.images)
        if self._stacked:
            H, W = self.images[0].shape[:2]
            self._shape = (H, W)
            self._image_rows = np.stack(self.images).reshape(-1, self.images[0].shape[2])
            self._dist_rows = np.stack(self.dist).reshape(-1)
            self._R = np.array([T[:3, :3] for T in self.T_cam_world])
            self._t = np.array([T[:3, 3] for T in self.T_cam_world])

    def sample(self, j: int, P: np.ndarray):
        """Distance to view j's silhouette [px] (N,) and colour (N, 3) at points P (N, 3)."""
        cam, T = self.cameras[j], self.T_cam_world[j]
        uv, _ = cam.project_masked(P @ T[:3, :3].T + T[:3, 3], near=1e-3)
        u, v = uv[:, 0], uv[:, 1]  # behind the camera: the pixel at depth 1 mm
        return _bilinear(self.dist[j], u, v), _bilinear(self.images[j], u, v)

    def _sample_pairs(self, view: np.ndarray, P: np.ndarray):
        """Distance [px] (M,) and colour (M, 3) of points P (M, 3), each in its view (M,)."""
        Pc = np.einsum("mij,mj->mi", self._R[view], P) + self._t[view]
        uv = np.empty((len(P), 2))
        for j in np.unique(view):  # behind the camera: the pixel at depth 1 mm
            sel = view == j
            uv[sel] = self.cameras[j].project_masked(Pc[sel], near=1e-3)[0]
        H, W = self._shape
        u = np.clip(uv[:, 0], 0, W - 1.001)
        v = np.clip(uv[:, 1], 0, H - 1.001)
        u0, v0 = u.astype(np.intp), v.astype(np.intp)  # floor: u, v >= 0
        a, b = u - u0, v - v0
        i00 = (view * H + v0) * W + u0
        w = np.stack([(1 - a) * (1 - b), a * (1 - b), (1 - a) * b, a * b])  # (4, M)
        idx = np.stack([i00, i00 + 1, i00 + W, i00 + W + 1])
        d = np.einsum("km,km->m", w, self._dist_rows[idx])
        colour = np.einsum("km,kmc->mc", w, self._image_rows[idx])
        return d, colour

    def residuals(
        self, P: np.ndarray, colours: np.ndarray, seen: np.ndarray, w: float, wc: float = 1.0
    ):
        """The residuals of [000 eqs. 1–2] of points P (N, 3) with colours (N, 3) in the
        views that see them (N, V): colour differences inside a silhouette, w x distance
        [px] outside."""
        if self._stacked:
            view, n = np.nonzero(seen.T)  # view-major: the colour terms, then the distances
            d, colour = self._sample_pairs(view, P[n])
            inside = d <= 0.5
            return np.concatenate(
                [(wc * (colour - colours[n]) * inside[:, None]).ravel(), w * d * ~inside]
            )
        out = []
        for j in range(len(self.cameras)):
            idx = np.flatnonzero(seen[:, j])
            d, colour_j = self.sample(j, P[idx])
            inside = d <= 0.5
            out.append((wc * (colour_j - colours[idx]) * inside[:, None]).ravel())
            out.append(w * d * ~inside)
        return np.concatenate(out) if out else np.zeros(0)

    def point_errors(self, P: np.ndarray, colours: np.ndarray, seen: np.ndarray, w: float):
        """(N,) each point's error averaged over the views that saw it [000 eqs. 1–3]: the RMS
        colour difference inside a silhouette, w x the distance [px] outside; NaN if unseen."""
        total = np.zeros(len(P))
        count = seen.sum(axis=1)
        for j in range(len(self.cameras)):
            idx = np.flatnonzero(seen[:, j])
            d, colour_j = self.sample(j, P[idx])
            diff = np.sqrt(np.mean((colour_j - colours[idx]) ** 2, axis=1))
            total[idx] += np.where(d <= 0.5, diff, w * d)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(count > 0, total / count, np.nan)


def align_rigid(
    csp0: SurfacePoints,
    frame0: tuple[list, list],
    csp1: SurfacePoints,
    frame1: tuple[list, list],
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    T_start: np.ndarray | None = None,
    config: AlignConfig | None = None,
) -> tuple[np.ndarray, dict]:
    """The motion T_1_0 (4, 4) taking the object from frame 0 to frame 1 (world frame).

    frame0, frame1: (images, silhouettes) of the two frames in the views of
    ``cameras`` at ``T_world_cams``, or their FrameViews; csp0, csp1: their CSPs. T_start: the
    initial guess (identity when None).
    """
    c = config or AlignConfig()
    f0, f1 = (
        f if isinstance(f, FrameViews) else FrameViews(*f, cameras, T_world_cams)
        for f in (frame0, frame1)
    )
    if len(f0.images) != len(cameras) or len(f1.images) != len(cameras):
        raise ConfigError("align_rigid: one image and silhouette per camera in both frames")
    T0 = np.eye(4) if T_start is None else np.asarray(T_start, float)
    centre = np.mean(np.vstack([csp0.points, csp1.points]), axis=0)  # rotate about the body

    def motion(x):
        dT = transform(so3_exp(x[3:]), x[:3])
        # the increment acts about the object's centre, after the start guess
        C = transform(np.eye(3), centre)
        return C @ dT @ np.linalg.inv(C) @ T0

    def residuals(x, wc=1.0):
        T = motion(x)
        Ti = np.linalg.inv(T)
        r_fwd = f1.residuals(csp0.points @ T[:3, :3].T + T[:3, 3], csp0.colours, csp0.seen,
                             c.distance_weight, wc)  # fmt: skip
        r_bwd = f0.residuals(csp1.points @ Ti[:3, :3].T + Ti[:3, 3], csp1.colours, csp1.seen,
                             c.distance_weight, wc)  # fmt: skip
        return np.concatenate([r_fwd, r_bwd])

    r0 = residuals(np.zeros(6))
    x = np.zeros(6)
    # First the silhouettes alone (a smooth, wide basin), then with the colours.
    for wc in (0.0, 1.0) if c.silhouettes_first else (1.0,):
        result = least_squares(
            residuals, x, loss="soft_l1", f_scale=c.loss_scale, diff_step=1e-3,
            x_scale=np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02]), max_nfev=c.max_evaluations,
            kwargs={"wc": wc},
        )  # fmt: skip
        x = result.x
    T = motion(x)
    info = {
        "cost_start": float(0.5 * np.sum(r0**2)),
        "cost": float(0.5 * np.sum(result.fun**2)),
        "evaluations": int(result.nfev),
        "rotation_deg": float(np.degrees(np.linalg.norm(so3_log(T[:3, :3])))),
    }
    return T, info


def motion_errors(
    csp: SurfacePoints,
    frame,
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    T: np.ndarray,
    distance_weight: float = AlignConfig.distance_weight,
) -> np.ndarray:
    """(N,) the error of each CSP moved by T (4, 4) against another frame's (images,
    silhouettes) or FrameViews, averaged over the views that saw it ([000 eq. 7]'s e_A, e_B)."""
    f = frame if isinstance(frame, FrameViews) else FrameViews(*frame, cameras, T_world_cams)
    T = np.asarray(T, float)
    return f.point_errors(
        csp.points @ T[:3, :3].T + T[:3, 3], csp.colours, csp.seen, distance_weight
    )


def refined_hull(
    grid: VoxelGrid,
    silhouettes_per_frame: list[list],
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    T_k_0: list[np.ndarray],
) -> VisualHull:
    """The hull of the object in frame 0's pose from all frames' silhouettes.

    T_k_0: the object's motion from frame 0 to frame k (identity for k = 0);
    frame k's cameras, seen from the object, stand at T_k_0^-1 T_world_cam.
    """
    if len(silhouettes_per_frame) != len(T_k_0):
        raise ConfigError("refined_hull: one motion per frame")
    sils, cams, poses = [], [], []
    for frame_sils, T in zip(silhouettes_per_frame, T_k_0, strict=True):
        Ti = np.linalg.inv(np.asarray(T, float))
        for s, cam, Tc in zip(frame_sils, cameras, T_world_cams, strict=True):
            sils.append(s)
            cams.append(cam)
            poses.append(Ti @ np.asarray(Tc, float))
    return carve(grid, sils, cams, poses)
