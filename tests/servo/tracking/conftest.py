"""Synthetic images for the tracking tests: a printed patch on a cluttered background."""

import numpy as np
import pytest

from servo.geometry.camera import CameraModel
from servo.interfaces import CameraFrame

W, H = 320, 240


def patch(rng, size=41) -> np.ndarray:
    """A red, textured 'package' (size x size x 3 uint8)."""
    p = np.zeros((size, size, 3), np.uint8)
    p[..., 0] = 200
    p[..., 1] = 30
    p[..., 2] = 40
    stripes = (np.add.outer(np.arange(size), np.arange(size)) // 4) % 2 == 0
    p[stripes] = (240, 200, 40)
    p[size // 3 : size // 2] = (250, 240, 220)
    noise = rng.integers(-20, 20, size=p.shape)
    return np.clip(p.astype(int) + noise, 0, 255).astype(np.uint8)


def background(rng) -> np.ndarray:
    """Grey-blue clutter without the patch's colours."""
    base = rng.integers(60, 140, size=(H // 8, W // 8, 1))
    img = np.kron(base, np.ones((8, 8, 1))).astype(np.uint8)
    img = np.repeat(img, 3, axis=2)
    img[..., 2] = np.clip(img[..., 2].astype(int) + 40, 0, 255)
    return img


def compose(bg, p, centre) -> np.ndarray:
    img = bg.copy()
    s = p.shape[0]
    u0, v0 = int(round(centre[0] - (s - 1) / 2)), int(round(centre[1] - (s - 1) / 2))
    img[v0 : v0 + s, u0 : u0 + s] = p
    return img


def frame(img, t=0.0) -> CameraFrame:
    return CameraFrame("hand", img, CameraModel.from_fovy(1.0, W, H), np.eye(4), t)


@pytest.fixture
def scene(rng):
    return background(rng), patch(rng)
