"""Rendered recognition scenes with ground-truth boxes [004 §3.1], [004 Fig. 2].

Every scene puts a random subset of the props (each present with probability
``present``, at least one) at random positions and yaws on the living-room
table, scales the lights, and points the stand-alone camera (60° fovy,
320 x 240, like the hand camera) from a random direction around the table
at a prop (or, sometimes, at an empty spot of the table) from a random
distance, aiming off-centre so objects fall anywhere in the image. Props
hide each other partly; the room (walls, shelf, sofa, floor, the robot)
is the background. Camera and props are placed kinematically; only
rendering runs.

Ground truth per scene and prop: the projected bounding box of the object
model and the visible share of its silhouette (segmentation pixels over
the area of the projected convex hull, cut to the image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from tqdm import tqdm

from envs.assets import prop_catalog
from envs.config import (
    TABLE_HALF_X_M,
    TABLE_HALF_Y_M,
    PropPlacement,
    SceneConfig,
    footprint_radius,
    footprints_clear,
)
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at, so3_exp, transform_points
from servo.objects import object_model

ROOM_X_M, ROOM_Y_M = (-2.2, 4.2), (-2.7, 2.7)  # where the camera may stand (inside the walls)
HIDDEN_Z_M = -5.0  # absent props are parked below the floor


@dataclass(frozen=True)
class RecognitionScenes:
    """Images (N, H, W, 3) uint8 and, per image, prop -> ground truth.

    ``boxes[i][prop]`` is (u0, v0, w, h) [px] of the projected object, cut
    to the image; ``visible[i][prop]`` its visible share in [0, 1];
    ``distance_m[i][prop]`` the camera-to-object-centre distance. Absent
    props (not in the scene or behind the camera) have no entry.
    """

    images: np.ndarray
    boxes: list[dict[str, tuple[float, float, float, float]]]
    visible: list[dict[str, float]]
    distance_m: list[dict[str, float]]
    camera: CameraModel
    props: tuple[str, ...]
    segmentation: np.ndarray | None = None  # (N, H, W) int8 index into props, -1 elsewhere


def _placements(
    rng: np.random.Generator, names: list[str]
) -> dict[str, tuple[float, float, float]]:
    """(x, y, yaw) on the table for ``names``, footprints 2 cm apart."""
    for _ in range(500):
        poses = {}
        for n in names:
            r = footprint_radius(n)
            poses[n] = (
                rng.uniform(-TABLE_HALF_X_M + r, TABLE_HALF_X_M - r),
                rng.uniform(-TABLE_HALF_Y_M + r, TABLE_HALF_Y_M - r),
                rng.uniform(-math.pi, math.pi),
            )
        if footprints_clear({n: p[:2] for n, p in poses.items()}, lambda a, b: 0.02):
            return poses
    raise ConfigError(f"could not place {len(names)} props on the table without overlap")


def _silhouette_area(camera: CameraModel, prop: str, T_cam_obj: np.ndarray) -> tuple:
    """(box (4,) cut to the image, pixel area of the whole projected convex hull) or None."""
    pts = transform_points(T_cam_obj, object_model(prop).outline_points(24))
    uv, in_front = camera.project_masked(pts, near=0.05)
    if not np.all(in_front):
        return None
    area = float(cv2.contourArea(cv2.convexHull(uv.astype(np.float32))))
    lo = np.clip(uv.min(axis=0), 0, [camera.width, camera.height])
    hi = np.clip(uv.max(axis=0), 0, [camera.width, camera.height])
    if area == 0 or np.any(hi - lo < 1):
        return None
    return (float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])), area


def render_recognition_scenes(
    n: int,
    seed: int,
    distance_m: tuple[float, float] = (0.4, 3.0),
    present: float = 0.75,
    props: tuple[str, ...] | None = None,
    light: tuple[float, float] = (0.45, 1.3),
    empty_aim: float = 0.15,
    keep_segmentation: bool = False,
    progress: bool = False,
) -> RecognitionScenes:
    """``n`` seeded scenes; ``distance_m`` from the camera to the prop it aims at.

    Args:
        present: probability that each prop is on the table.
        light: range of the factor on the lights' intensity.
        empty_aim: share of scenes aimed at a random point of the table top.
        keep_segmentation: also return the segmentation images (for checks).
        progress: show a progress bar (stderr).
    """
    names = tuple(props or prop_catalog())
    for p in names:
        object_model(p)
    if not 0.1 <= distance_m[0] <= distance_m[1] <= 5.0:
        raise ConfigError(f"distance_m must lie in [0.1, 5] m, got {distance_m}")
    if not 0.0 < present <= 1.0:
        raise ConfigError(f"present must be in (0, 1], got {present}")
    rng = np.random.default_rng([seed, 0x5C3E])
    start = _placements(rng, list(names))
    config = SceneConfig(props=tuple(PropPlacement(p, *start[p]) for p in names))
    sim = Simulation(config, observe_cameras=("standalone",))
    sim.reset(seed)
    table = np.array([*sim.T_world_prop(names[0])[:2, 3], sim.table_top_z])
    images, boxes, visible, dist, segs = [], [], [], [], []
    for _ in tqdm(range(n), desc="rendering recognition scenes", disable=not progress):
        on_table = [p for p in names if rng.random() < present] or [names[rng.integers(len(names))]]
        poses = _placements(rng, on_table)
        for p in names:
            T = np.eye(4)
            if p in poses:
                x, y, yaw = poses[p]
                T[:3, :3] = so3_exp(np.array([0.0, 0.0, yaw]))
                T[:3, 3] = table + [x, y, sim.scene.props[p].half_height + 2e-4]
            else:
                T[:3, 3] = [0.0, 0.0, HIDDEN_Z_M]
            sim.place_prop(p, T)
        if rng.random() < empty_aim:
            aim = table + [rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.5), 0.05]
        else:
            aim = sim.T_world_prop(on_table[rng.integers(len(on_table))])[:3, 3]
        for _attempt in range(100):
            d = rng.uniform(*distance_m)
            az = rng.uniform(-math.pi, math.pi)
            height = rng.uniform(0.05, min(1.0, 0.9 * d))  # camera above the table top
            horizontal = math.sqrt(d**2 - height**2)
            eye = aim + [horizontal * math.cos(az), horizontal * math.sin(az), height]
            if ROOM_X_M[0] < eye[0] < ROOM_X_M[1] and ROOM_Y_M[0] < eye[1] < ROOM_Y_M[1]:
                break
        T0 = look_at(eye, aim)
        off = rng.uniform(-0.35, 0.35, 2) * d * np.tan(np.radians(30.0))
        T_world_cam = look_at(eye, aim + T0[:3, 0] * off[0] * 1.33 + T0[:3, 1] * off[1])
        T_world_cam[:3, :3] = T_world_cam[:3, :3] @ so3_exp(
            np.array([0.0, 0.0, rng.normal(0.0, 0.05)])
        )
        sim.place_camera("standalone", T_world_cam, fovy_deg=60.0)
        sim.scale_lights(rng.uniform(*light))
        camera = sim.camera_model("standalone")
        images.append(sim.render("standalone", noise=False))
        seg = sim.segmentation("standalone")
        if keep_segmentation:
            segs.append(seg.astype(np.int8))
        T_cam_world = invert(sim.T_world_camera("standalone"))
        b, v, dd = {}, {}, {}
        for i, p in enumerate(names):
            if p not in poses:
                continue
            T = T_cam_world @ sim.T_world_prop(p)
            sil = _silhouette_area(camera, p, T)
            if sil is None:
                continue
            b[p] = sil[0]
            v[p] = min(1.0, float(np.count_nonzero(seg == i)) / sil[1])
            dd[p] = float(np.linalg.norm(T[:3, 3]))
        boxes.append(b)
        visible.append(v)
        dist.append(dd)
    camera = sim.camera_model("standalone")
    sim.close()
    return RecognitionScenes(
        np.array(images), boxes, visible, dist, camera, names,
        np.array(segs) if keep_segmentation else None,
    )  # fmt: skip
