"""The eigenspace pose model: appearance of an object against its pose [004 §5.2].

Training: views of the object at known poses T_cam_obj (the paper's 96:
8 rotations at each of 3 elevations at 4 depths; or a denser grid); from
each, a square window around the object's detection box, resized to
100 x 100 colour pixels and normalised to unit intensity norm, is projected
into a PCA eigenspace (scikit-learn), and the pose is stored with its point.

Query: the crop around the detected object is projected and its pose read
off the closest point of the pose manifold, interpolated between training
views: around each of the nearest training points the manifold is the fan
of segments and triangles it forms with the training views nearest to it in
rotation (at its distance), and the rotation is interpolated with the
closest point's barycentric weights (:class:`ManifoldPatch`). (The plain
inverse-distance mean of the nearest training points, also available, mixes
one rotation seen at neighbouring distances, which scale normalisation makes
alike.) Each training pose is first turned about the camera centre
from its own box centre onto the optical axis, and at the end onto the ray
through the detected box's centre (offset compensation: the object may sit
anywhere in the image); crops being scale-normalised, the distance is set
so that the model's projected box has the detected box's size
(:mod:`servo.pose.initializer`). The result is the starting pose that the edge
tracker refines [004 §5.3].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import cv2
import numpy as np
from sklearn.decomposition import PCA

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import so3_exp, so3_log


@dataclass(frozen=True)
class EigenspaceConfig:
    """Parameters of the eigenspace pose model.

    Attributes:
        crop_px: side of the normalised crops (the paper's 100 x 100).
        window_scale: side of the square window cut around the object, in
            units of the larger side of its detection box: crops are scale
            normalised, and the distance comes from the box size against
            the neighbours' (scale compensation, beside the offset one).
        components: eigenspace dimension.
        interpolation: how a query's pose is read off the pose manifold:
            ``manifold`` the closest point of the manifold linearised around
            the nearest training point (its patch: the training views nearest
            to it in rotation at its distance); ``inverse_distance`` the
            inverse-distance mean of the ``neighbours`` nearest training
            points (in a grid with several distances these are one rotation
            at neighbouring distances, which scale normalisation makes look
            alike, so this is in effect the nearest rotation).
        neighbours: training points interpolated per query (inverse_distance).
        patch_size: training views in each point's manifold patch (the 3 x 3
            block of a grid of rotations around it).
        patch_candidates: the nearest training points whose patches are tried;
            the patch whose closest point is nearest to the query wins.
    """

    crop_px: int = 100
    window_scale: float = 1.25
    components: int = 24
    interpolation: str = "manifold"
    neighbours: int = 3
    patch_size: int = 8
    patch_candidates: int = 4

    def __post_init__(self) -> None:
        if self.crop_px < 8 or self.window_scale <= 0 or self.neighbours < 1:
            raise ConfigError(f"EigenspaceConfig out of range: {self}")
        if self.interpolation not in ("manifold", "inverse_distance"):
            raise ConfigError(
                f"EigenspaceConfig.interpolation must be 'manifold' or 'inverse_distance', "
                f"got {self.interpolation!r}"
            )
        if self.patch_size < 2:
            raise ConfigError(f"EigenspaceConfig.patch_size must be >= 2, got {self.patch_size}")


def crop_around(
    image: np.ndarray,
    window: tuple[float, float, float, float],
    config: EigenspaceConfig,
    roll_rad: float = 0.0,
) -> np.ndarray:
    """(crop_px, crop_px, 3) float32 square crop around a box (u0, v0, w, h) [px], unit norm.

    ``roll_rad``: the crop's axes are turned by this angle in the image
    (x right, y down), so that a direction at that angle from the image's
    up appears straight up in the crop.
    """
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ConfigError(f"image must be (H, W, 3), got {img.shape}")
    u0, v0, w, h = window
    if not (w > 0 and h > 0):
        raise ConfigError(f"window must have a positive size, got {window}")
    side = config.window_scale * max(w, h)
    c = (config.crop_px - 1) / 2.0
    cos, sin = np.cos(roll_rad), np.sin(roll_rad)
    A = side / config.crop_px * np.array([[cos, -sin], [sin, cos]])  # crop -> image
    centre = np.array([u0 + w / 2.0, v0 + h / 2.0])
    M = np.hstack([A, (centre - A @ np.array([c, c]))[:, None]])
    crop = cv2.warpAffine(
        img,
        M,
        (config.crop_px, config.crop_px),
        flags=cv2.INTER_AREA | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    ).astype(np.float32)
    return crop / max(float(np.linalg.norm(crop)), 1e-6)


def image_roll_of_up(camera: CameraModel, centre_uv: np.ndarray, up_cam: np.ndarray) -> float:
    """Angle [rad] from the image's up to the image of the direction up_cam (3,) at centre_uv.

    Positive clockwise on screen (x right, y down): the roll that
    :func:`crop_around` undoes so the crop shows "up" upwards.
    """
    X = camera.back_project(np.asarray(centre_uv, float).reshape(1, 2), 1.0)[0]
    uv0 = camera.project(X[None])[0]
    uv1 = camera.project((X + 1e-3 * np.asarray(up_cam, float))[None])[0]
    d = uv1 - uv0
    return float(np.arctan2(d[0], -d[1]))


def window_centre(window) -> np.ndarray:
    u0, v0, w, h = window
    return np.array([u0 + w / 2.0, v0 + h / 2.0])


def window_size(window) -> float:
    """Apparent size [px] of a box: the geometric mean of its sides."""
    return float(np.sqrt(window[2] * window[3]))


def rotation_onto_ray(camera: CameraModel, centre_uv: np.ndarray) -> np.ndarray:
    """R (3, 3): the smallest rotation taking the optical axis onto the ray through centre_uv."""
    ray = camera.back_project(np.asarray(centre_uv, float).reshape(1, 2), 1.0)[0]
    ray /= np.linalg.norm(ray)
    axis = np.cross([0.0, 0.0, 1.0], ray)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.eye(3)
    return so3_exp(axis / s * np.arctan2(s, ray[2]))


class EigenspacePoseModel:
    """PCA eigenspace of one object's training crops with their (centred) poses."""

    def __init__(self, config: EigenspaceConfig | None = None) -> None:
        self.config = config or EigenspaceConfig()
        self.pca: PCA | None = None
        self.points: np.ndarray | None = None  # (N, components)
        self.poses: np.ndarray | None = None  # (N, 4, 4) T_cam_obj of the training views
        self.windows: np.ndarray | None = None  # (N, 4) [px] detection boxes in the training views
        self.camera: CameraModel | None = None
        self.patches: list[ManifoldPatch | None] = []  # per training point (interpolation)
        self.train_seconds = 0.0

    def fit(
        self, images: np.ndarray, poses: np.ndarray, windows: np.ndarray, camera: CameraModel
    ) -> EigenspacePoseModel:
        """Train on views (N, H, W, 3) with poses (N, 4, 4) and detection boxes (N, 4) [px]."""
        windows = np.asarray(windows, float).reshape(-1, 4)
        crops = np.array(
            [crop_around(im, w, self.config) for im, w in zip(images, windows, strict=True)]
        )
        poses = np.asarray(poses, float)
        self.windows, self.camera = windows, camera
        if len(crops) != len(poses) or len(crops) < 2:
            raise ConfigError(
                f"need >= 2 crops with one pose each, got {len(crops)} and {len(poses)}"
            )
        t0 = time.perf_counter()
        X = crops.reshape(len(crops), -1)
        k = min(self.config.components, len(X) - 1)
        self.pca = PCA(n_components=k, svd_solver="randomized", random_state=0).fit(X)
        self.points = self.pca.transform(X)
        self.poses = poses
        self.patches = manifold_patches(
            self.points, self._centred_rotations(), self._depths(), self.config.patch_size
        )
        self.train_seconds = time.perf_counter() - t0
        return self

    def _centred_rotations(self) -> np.ndarray:
        """(N, 3, 3) training rotations turned so each view's box centre is on the axis."""
        return np.array(
            [
                rotation_onto_ray(self.camera, window_centre(w)).T @ T[:3, :3]
                for w, T in zip(self.windows, self.poses, strict=True)
            ]
        )

    def _depths(self) -> np.ndarray:
        return np.linalg.norm(self.poses[:, :3, 3], axis=1)

    def query(self, crop: np.ndarray, size_px: float) -> tuple[np.ndarray, np.ndarray]:
        """(T_cam_obj (4, 4) for an object on the optical axis, distances (k,) to the neighbours).

        ``crop`` is the query crop, ``size_px`` its box's apparent size. Each
        neighbour's pose is turned about the camera centre so that its box
        centre lies on the optical axis and its distance is scaled by the
        ratio of box sizes; then the poses are interpolated.
        """
        if self.config.interpolation == "inverse_distance":
            poses, d = self.hypotheses(crop, size_px, self.config.neighbours)
            return interpolate_poses(poses, d), d
        k = self.config.patch_candidates
        poses, d = self.hypotheses(crop, size_px, k)
        p = self.pca.transform(np.asarray(crop, np.float32).reshape(1, -1))[0]
        nearest = np.argsort(np.linalg.norm(self.points - p, axis=1))[:k]
        best, best_residual = poses[0], np.inf
        for T, i in zip(poses, nearest, strict=True):
            patch = self.patches[i] if i < len(self.patches) else None
            if patch is None:
                residual = float(np.linalg.norm(p - self.points[i]))
                if residual < best_residual:
                    best, best_residual = T, residual
                continue
            delta, residual = patch.closest(p - self.points[i])
            if residual < best_residual:
                best, best_residual = T.copy(), residual
                best[:3, :3] = T[:3, :3] @ so3_exp(delta)
        return best, d

    def hypotheses(self, crop: np.ndarray, size_px: float, k: int) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest training poses (k, 4, 4), centred as in :meth:`query`, and distances."""
        if self.pca is None:
            raise ConfigError("EigenspacePoseModel.query before fit")
        p = self.pca.transform(np.asarray(crop, np.float32).reshape(1, -1))[0]
        d = np.linalg.norm(self.points - p, axis=1)
        idx = np.argsort(d)[:k]
        centred = []
        for i in idx:
            R = rotation_onto_ray(self.camera, window_centre(self.windows[i])).T
            T = np.eye(4)
            T[:3, :3] = R @ self.poses[i, :3, :3]
            T[:3, 3] = R @ self.poses[i, :3, 3] * (window_size(self.windows[i]) / size_px)
            centred.append(T)
        return np.array(centred), d[idx]

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything needed to rebuild the model (for a cache file)."""
        return {
            "components": self.pca.components_,
            "mean": self.pca.mean_,
            "points": self.points,
            "poses": self.poses,
            "windows": self.windows,
            "K": self.camera.K,
            "image_size": np.array([self.camera.width, self.camera.height]),
        }

    @classmethod
    def from_arrays(cls, arrays: dict, config: EigenspaceConfig) -> EigenspacePoseModel:
        model = cls(config)
        pca = PCA(n_components=len(arrays["components"]))
        pca.components_ = np.asarray(arrays["components"])
        pca.mean_ = np.asarray(arrays["mean"])
        pca.n_components_ = len(pca.components_)
        pca.whiten = False
        model.pca, model.points, model.poses = (
            pca,
            np.asarray(arrays["points"]),
            np.asarray(arrays["poses"]),
        )
        model.windows = np.asarray(arrays["windows"])
        w, h = (int(v) for v in arrays["image_size"])
        model.camera = CameraModel(np.asarray(arrays["K"]), w, h)
        model.patches = manifold_patches(
            model.points, model._centred_rotations(), model._depths(), config.patch_size
        )
        return model


@dataclass(frozen=True)
class ManifoldPatch:
    """The pose manifold around one training point p0, as the fan of triangles it
    forms with its neighbours ([004 §5.2]: the closest point on the manifold,
    interpolated between the training views).

    The neighbours j are the training views nearest to it in rotation at its
    depth, with eigenspace offsets d_j = p_j - p0 and rotation vectors
    delta_j = log(R0^T R_j). The manifold is taken as the segments p0 p_j and
    the triangles p0 p_j p_k; a query p0 + dp maps to its closest point
    p0 + a d_j + b d_k (a, b >= 0, a + b <= 1) and to the rotation
    R0 exp(a delta_j + b delta_k). Nothing is extrapolated past the
    neighbours, so a coarse grid (the paper's 45° steps) interpolates as
    safely as a dense one.

    Attributes:
        offsets: (K, C) d_j; rotations: (K, 3) delta_j [rad].
    """

    offsets: np.ndarray
    rotations: np.ndarray

    def closest(self, dp: np.ndarray) -> tuple[np.ndarray, float]:
        """(delta (3,) [rad] from R0 of the manifold point closest to p0 + dp, the distance
        from p0 + dp to it [eigenspace units])."""
        D = self.offsets
        G = D @ D.T  # (K, K) Gram matrix of the offsets
        r = D @ dp  # (K,)
        dd = float(dp @ dp)
        g = np.diag(G)
        # the vertex p0 and the segments p0 p_j
        best_delta, best = np.zeros(3), dd
        lam = np.clip(r / np.maximum(g, 1e-18), 0.0, 1.0)
        seg = dd - 2 * lam * r + lam**2 * g
        j = int(np.argmin(seg))
        if seg[j] < best:
            best_delta, best = lam[j] * self.rotations[j], float(seg[j])
        # the triangles p0 p_j p_k: unconstrained least squares, kept where inside
        jj, kk = np.triu_indices(len(D), 1)
        gjj, gkk, gjk = g[jj], g[kk], G[jj, kk]
        det = gjj * gkk - gjk**2
        ok = det > 1e-12 * np.maximum(gjj * gkk, 1e-30)
        det = np.where(ok, det, 1.0)
        a = (gkk * r[jj] - gjk * r[kk]) / det
        b = (gjj * r[kk] - gjk * r[jj]) / det
        inside = ok & (a >= 0) & (b >= 0) & (a + b <= 1)
        if np.any(inside):
            tri = dd - 2 * (a * r[jj] + b * r[kk]) + a**2 * gjj + 2 * a * b * gjk + b**2 * gkk
            tri = np.where(inside, tri, np.inf)
            t = int(np.argmin(tri))
            if tri[t] < best:
                best = float(tri[t])
                best_delta = a[t] * self.rotations[jj[t]] + b[t] * self.rotations[kk[t]]
        return best_delta, math.sqrt(max(best, 0.0))


def manifold_patches(
    points: np.ndarray, rotations: np.ndarray, depths: np.ndarray, size: int
) -> list[ManifoldPatch | None]:
    """Per training point (N, C) its :class:`ManifoldPatch` from the ``size`` training views
    nearest to it in rotation (N, 3, 3) among those at its depth (N,) [m] (within 5 %; all
    views where none is); None where no other view differs in rotation."""
    n = len(points)
    # relative rotation angles of every pair: |log(R_i^T R_j)| from the trace
    traces = np.einsum("iab,jab->ij", rotations, rotations)
    angles = np.arccos(np.clip((traces - 1.0) / 2.0, -1.0, 1.0))
    same_depth = np.abs(np.log(depths[:, None] / depths[None, :])) < 0.05
    patches: list[ManifoldPatch | None] = []
    for i in range(n):
        candidates = np.flatnonzero(same_depth[i] & (angles[i] > 1e-6))
        if len(candidates) < 2:
            candidates = np.flatnonzero(angles[i] > 1e-6)
        nearest = candidates[np.argsort(angles[i, candidates])[:size]]
        if len(nearest) == 0:
            patches.append(None)
            continue
        delta = np.array([so3_log(rotations[i].T @ rotations[j]) for j in nearest])  # (K, 3)
        patches.append(ManifoldPatch(points[nearest] - points[i], delta))
    return patches


def interpolate_poses(poses: np.ndarray, distances: np.ndarray) -> np.ndarray:
    """Inverse-distance weighted mean of poses (k, 4, 4); an exact match returns its pose."""
    if distances[0] < 1e-9:
        return poses[0].copy()
    w = 1.0 / distances
    w /= w.sum()
    R0 = poses[0, :3, :3]
    dw = sum(wi * so3_log(R0.T @ T[:3, :3]) for wi, T in zip(w, poses, strict=True))
    T = np.eye(4)
    T[:3, :3] = R0 @ so3_exp(dw)
    T[:3, 3] = np.einsum("k,ki->i", w, poses[:, :3, 3])
    return T
