"""The person's points in a room's depth views, and where the person stands.

* :func:`person_points`: every depth view's foreground against its background (the
  empty room, servo.human.common.depth), less the points on the known bodies of the
  frames (CameraFrame.occluders: the robot's links and what it holds, placed by its
  kinematics), in the frames' world;
* :func:`tallest_cluster`: the points binned on a floor grid, the occupied cells joined
  into clusters, the largest cluster standing tall enough to be a person.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from servo.errors import ConfigError
from servo.human.common.depth import DepthBackground, depth_points
from servo.interfaces import CameraFrame


def person_points(
    frames: dict[str, CameraFrame], backgrounds: dict[str, DepthBackground], margin_m: float
) -> np.ndarray:
    """(M, 3) [m]: the foreground points of every depth view (in name order), less those
    on the frames' occluders grown by margin_m."""
    views = {n: f for n, f in frames.items() if f.depth is not None}
    if not views:
        raise ConfigError("RoomBodyTracker needs frames with depth (a room's RGB-D cameras)")
    out = []
    for name, f in sorted(views.items()):
        if name not in backgrounds:
            raise ConfigError(f"RoomBodyTracker: no depth background for view '{name}'")
        mask = backgrounds[name].foreground(f.depth)
        P = depth_points(f.depth, mask, f.camera, np.eye(4))  # camera frame
        if f.occluders and len(P):
            P = P[~inside_boxes(P, f.occluders, margin_m)]
        T = np.asarray(f.T_base_cam, dtype=float)
        out.append(P @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(out)


def tallest_cluster(
    P: np.ndarray, cell_m: float, min_cell_points: int, min_points: int, min_height_m: float
) -> np.ndarray | None:
    """The points of the largest floor-grid cluster (cells of cell_m [m] holding at least
    min_cell_points, 8-connected) with at least min_points whose top (98th percentile of
    z) reaches min_height_m [m]; None without one."""
    if len(P) < min_points:
        return None
    cell = np.floor(P[:, :2] / cell_m).astype(int)
    cell -= cell.min(axis=0)
    grid = np.zeros(cell.max(axis=0) + 1, dtype=int)
    np.add.at(grid, (cell[:, 0], cell[:, 1]), 1)
    labels, n = ndimage.label(grid >= min_cell_points, structure=np.ones((3, 3)))
    point_label = labels[cell[:, 0], cell[:, 1]]
    best, best_n = None, min_points - 1
    for k in range(1, n + 1):
        sel = point_label == k
        if sel.sum() > best_n and np.percentile(P[sel, 2], 98) >= min_height_m:
            best, best_n = sel, int(sel.sum())
    return None if best is None else P[best]


def inside_boxes(P: np.ndarray, boxes, margin_m: float) -> np.ndarray:
    """(N,) bool: whether each point (N, 3) lies in one of the boxes (OrientedBox, same
    frame) grown by margin_m. A depth point on the robot lies on one of its boxes (a
    ray through a box ends on it), so for depth this is the occlusion test.

    Per box, only the points within its bounding sphere are turned into its frame
    (a robot link's box holds a small share of a view's points)."""
    P = np.asarray(P, dtype=float).reshape(-1, 3)
    inside = np.zeros(len(P), dtype=bool)
    for box in boxes:
        half = np.asarray(box.half_size_m) + margin_m
        R, c = box.T_frame_box[:3, :3], box.T_frame_box[:3, 3]
        d = P - c
        near = np.flatnonzero(np.einsum("ij,ij->i", d, d) <= half @ half)
        if len(near):
            local = d[near] @ R  # R^T (p - c), row-wise
            inside[near[np.all(np.abs(local) <= half, axis=1)]] = True
    return inside
