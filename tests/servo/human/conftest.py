"""A ring of synthetic calibrated cameras for the multi-view tests."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def camera_ring():
    """camera_ring(n, radius, height, target, phase) -> n OpenCV poses T_world_cam (4, 4)
    on a horizontal circle about the z axis, all looking at ``target``."""

    def ring(n, radius=3.0, height=1.5, target=(0.0, 0.0, 0.0), phase=0.0):
        target = np.asarray(target, dtype=float)
        poses = []
        for k in range(n):
            a = 2 * np.pi * k / n + phase
            eye = np.array([radius * np.cos(a), radius * np.sin(a), height])
            z = (target - eye) / np.linalg.norm(target - eye)
            x = np.cross(z, [0.0, 0.0, 1.0])
            x /= np.linalg.norm(x)
            T = np.eye(4)
            T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
            T[:3, 3] = eye
            poses.append(T)
        return poses

    return ring


def _sphere_colour(n: np.ndarray) -> np.ndarray:
    """A smooth pattern on a sphere from its surface normal n (..., 3) in the object frame."""
    lon, lat = np.arctan2(n[..., 1], n[..., 0]), np.arcsin(np.clip(n[..., 2], -1, 1))
    return np.stack(
        [128 + 90 * np.sin(3 * lon), 128 + 90 * np.cos(4 * lat), 128 + 90 * np.sin(2 * lon + lat)],
        -1,
    )


def _render_sphere(cam, T_cam, T_obj, radius):
    """Image (H, W, 3) uint8 and silhouette of a textured Lambertian sphere posed by T_obj
    (world <- object) in a view at T_cam (ray casting; the texture turns with the sphere)."""
    centre = T_obj[:3, 3]
    u, v = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    d = np.stack([(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, np.ones_like(u, float)], -1)
    d = d @ T_cam[:3, :3].T
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    oc = T_cam[:3, 3] - centre
    b = d @ oc
    disc = b**2 - (oc @ oc - radius**2)
    hit = disc >= 0
    t = -b - np.sqrt(np.where(hit, disc, 0.0))
    n_obj = ((T_cam[:3, 3] + t[..., None] * d - centre) / radius) @ T_obj[:3, :3]
    img = np.where(hit[..., None], _sphere_colour(n_obj), 40.0)
    return np.clip(img, 0, 255).astype(np.uint8), hit


@pytest.fixture
def textured_sphere():
    """(render(cam, T_cam, T_obj, radius) -> (image, silhouette), colour(normal_obj))."""
    return _render_sphere, _sphere_colour
