"""Pinhole camera model in the OpenCV convention.

Camera frame: x right, y down, z forward (optical axis). Pixel (u, v) =
(column, row) with (0, 0) the centre of the top-left pixel, so the image
spans u in [-0.5, W - 0.5]. No lens distortion (the simulator renders none).

Points behind the camera. :meth:`CameraModel.project` refuses them (ValueError):
use it where every point must be in front. Where some points may lie behind or
on the camera plane (a model partly behind the camera, a body crossing the
image plane), :meth:`CameraModel.project_masked` returns finite pixels for all
of them together with the mask ``in_front = z >= near``; the pixels of points
outside the mask are placeholders (the point is projected as if its depth were
``near``) and mean nothing: callers use only ``uv[in_front]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.errors import ConfigError


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics K (3, 3) [px] and image size.

    Attributes:
        K: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] in pixels.
        width, height: image size [px].
    """

    K: np.ndarray
    width: int
    height: int

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=float)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)):
            raise ConfigError(f"CameraModel.K must be a finite (3, 3) matrix, got {K!r}")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1.0:
            raise ConfigError(f"CameraModel.K needs fx, fy > 0 and K[2, 2] == 1, got {K!r}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ConfigError(
                f"CameraModel width/height must be positive, got {self.width}x{self.height}"
            )
        K.setflags(write=False)
        object.__setattr__(self, "K", K)

    @classmethod
    def from_fovy(cls, fovy_rad: float, width: int, height: int) -> CameraModel:
        """Square-pixel camera with vertical field of view fovy [rad], centred axis."""
        if not 0.0 < fovy_rad < np.pi:
            raise ConfigError(f"fovy must be in (0, pi) rad, got {fovy_rad}")
        f = 0.5 * height / np.tan(0.5 * fovy_rad)
        K = np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])
        return cls(K, int(width), int(height))

    fx = property(lambda self: float(self.K[0, 0]), doc="Focal length along u [px].")
    fy = property(lambda self: float(self.K[1, 1]), doc="Focal length along v [px].")
    cx = property(lambda self: float(self.K[0, 2]), doc="Principal point u [px].")
    cy = property(lambda self: float(self.K[1, 2]), doc="Principal point v [px].")

    def _pixels(self, p: np.ndarray, z: np.ndarray) -> np.ndarray:
        return np.stack([self.fx * p[:, 0] / z + self.cx, self.fy * p[:, 1] / z + self.cy], axis=1)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) [px] of points (N, 3) [m] in the camera frame.

        Raises ValueError if any point has z <= 0 (on or behind the camera plane);
        see :meth:`project_masked` for point sets that may reach behind the camera.
        """
        p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        z = p[:, 2]
        if np.any(z <= 0):
            raise ValueError("project: every point needs z > 0 in the camera frame")
        return self._pixels(p, z)

    def project_masked(
        self, points_cam: np.ndarray, near: float = 1e-6
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pixels (N, 2) [px] of points (N, 3) [m] at any depth, and the mask in_front (N,).

        ``in_front[i]`` is ``z_i >= near`` (near [m] > 0). For those points the pixels
        equal :meth:`project`'s. A point with ``z < near`` gets the pixel it would have
        at depth ``near`` (finite, never NaN or inf) and ``in_front`` False: its pixel
        is a placeholder, not a projection, and callers must not use it.
        """
        if not near > 0:
            raise ValueError(f"project_masked: near must be > 0 [m], got {near}")
        p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        in_front = p[:, 2] >= near
        return self._pixels(p, np.maximum(p[:, 2], near)), in_front

    @staticmethod
    def normalised(points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised image coordinates (N, 2) (X/Z, Y/Z) and depths Z (N,) [m] of points
        (N, 3) [m] in the camera frame: the projection of a camera with K = I.

        Raises ValueError, as :meth:`project` does, if any point has z <= 0.
        """
        p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        if np.any(p[:, 2] <= 0):
            raise ValueError("normalised: every point needs z > 0 in the camera frame")
        return p[:, :2] / p[:, 2:3], p[:, 2]

    def back_project(self, pixels: np.ndarray, depth: np.ndarray | float) -> np.ndarray:
        """Camera-frame points (N, 3) [m] of pixels (N, 2) at depths z (N,) [m]."""
        uv = np.asarray(pixels, dtype=float).reshape(-1, 2)
        z = np.broadcast_to(np.asarray(depth, dtype=float), (uv.shape[0],))
        x = (uv[:, 0] - self.cx) / self.fx * z
        y = (uv[:, 1] - self.cy) / self.fy * z
        return np.stack([x, y, z], axis=1)

    def in_image(self, pixels: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean (N,): pixel lies inside the image, ``margin`` px from its border."""
        uv = np.asarray(pixels, dtype=float).reshape(-1, 2)
        return (
            (uv[:, 0] >= -0.5 + margin)
            & (uv[:, 0] <= self.width - 0.5 - margin)
            & (uv[:, 1] >= -0.5 + margin)
            & (uv[:, 1] <= self.height - 0.5 - margin)
        )
