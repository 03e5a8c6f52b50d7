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
