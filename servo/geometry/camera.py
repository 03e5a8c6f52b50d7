"""Pinhole camera model in the OpenCV convention.

Camera frame: x right, y down, z forward (optical axis). Pixel (u, v) =
(column, row) with (0, 0) the centre of the top-left pixel, so the image
spans u in [-0.5, W - 0.5]. No lens distortion (the simulator renders none).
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

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) [px] of points (N, 3) [m] in the camera frame (z > 0)."""
        p = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        z = p[:, 2]
        if np.any(z <= 0):
            raise ValueError("project: every point needs z > 0 in the camera frame")
        u = self.fx * p[:, 0] / z + self.cx
        v = self.fy * p[:, 1] / z + self.cy
        return np.stack([u, v], axis=1)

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
