"""Rendered 6-DOF model-tracking sequences with ground truth [004 §5].

One prop on the living-room table, seen by the stand-alone camera (60°
field of view, 320 x 240) that moves on a scripted path: it approaches from
``start_m`` to ``end_m`` while circling the prop by ``sweep_deg`` (the prop
turns by that much in the camera frame) at 25-45° elevation. Optionally
another prop slides between camera and target for a third of the sequence
(partial occlusion), and the lights dim to 45 % for the last third. Camera
and props are placed kinematically; only rendering runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at
from servo.objects import object_model

OCCLUDERS = {"default": "cleaner_bottle", "cleaner_bottle": "rice_package"}


@dataclass(frozen=True)
class ModelSequence:
    """Frames (N, H, W, 3) uint8, T_cam_obj ground truth (N, 4, 4), occluded flags (N,):
    the occluder is between camera and prop, and outline_hidden (N,) in [0, 1]: the share
    of the prop's outline (the boundary pixels of its silhouette with nothing in front of
    it) that something in front hides (0 in the frames without the occluder)."""

    prop: str
    seed: int
    frames: np.ndarray
    T_cam_obj: np.ndarray
    occluded: np.ndarray
    camera: CameraModel
    outline_hidden: np.ndarray


def hidden_outline_share(seen: np.ndarray, alone: np.ndarray) -> float:
    """Share of the boundary pixels of the mask ``alone`` (H, W) bool — the prop's
    silhouette with nothing in front of it — that are not in ``seen`` (H, W) bool, the
    prop's pixels as rendered (0 when ``alone`` is empty)."""
    mask = alone.astype(np.uint8)
    boundary = alone & ~cv2.erode(mask, np.ones((3, 3), np.uint8)).astype(bool)
    n = int(boundary.sum())
    return float((boundary & ~seen).sum()) / n if n else 0.0


def render_model_sequence(
    prop: str,
    seed: int,
    n_frames: int = 120,
    start_m: float = 1.2,
    end_m: float = 0.3,
    sweep_deg: float = 100.0,
    occlusion: bool = True,
    lighting_change: bool = True,
) -> ModelSequence:
    """Render one seeded sequence of ``prop`` (see the module docstring)."""
    object_model(prop)  # names an unknown prop
    rng = np.random.default_rng([seed, 6])
    occluder = OCCLUDERS.get(prop, OCCLUDERS["default"])
    yaw = rng.uniform(-math.pi, math.pi)
    props = (PropPlacement(prop, 0.0, 0.0, yaw), PropPlacement(occluder, 0.3, 0.3, 0.0))
    sim = Simulation(SceneConfig(props=props), observe_cameras=("standalone",))
    sim.reset(seed)
    T_world_obj = sim.T_world_prop(prop)
    centre = T_world_obj[:3, 3]
    az0 = rng.uniform(-math.pi, math.pi)
    el0, el1 = math.radians(rng.uniform(25, 35)), math.radians(rng.uniform(35, 45))
    direction = rng.choice([-1.0, 1.0])
    aim = rng.uniform(-0.02, 0.02, 3)  # the camera does not look exactly at the centre
    frames, poses, occluded, hidden = [], [], [], []
    index = sim.prop_names.index(prop)
    T_away = np.eye(4)
    T_away[:3, 3] = [centre[0] + 0.3, centre[1] + 0.3, sim.table_top_z + 0.12]
    for k in range(n_frames):
        s = k / max(n_frames - 1, 1)
        d = start_m + (end_m - start_m) * s
        az = az0 + direction * math.radians(sweep_deg) * s
        el = el0 + (el1 - el0) * s
        eye = centre + d * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        T_world_cam = look_at(eye, centre + aim)
        sim.place_camera("standalone", T_world_cam, fovy_deg=60.0)
        occ = occlusion and 0.35 <= s <= 0.65
        if occ:  # slides across, between camera and prop, covering part of it
            u = (s - 0.35) / 0.3
            side = np.cross([0.0, 0.0, 1.0], (eye - centre) / np.linalg.norm(eye - centre))
            side /= np.linalg.norm(side)
            pos = centre + 0.2 * (eye - centre) / np.linalg.norm(eye - centre)
            pos = pos + side * (0.16 - 0.10 * u)
            T_occ = np.eye(4)
            T_occ[:3, 3] = [pos[0], pos[1], sim.table_top_z + 0.12]
            sim.place_prop(occluder, T_occ)
            seen = sim.segmentation("standalone") == index
            sim.place_prop(occluder, T_away)
            alone = sim.segmentation("standalone") == index
            sim.place_prop(occluder, T_occ)
            hidden.append(hidden_outline_share(seen, alone))
        else:
            sim.place_prop(occluder, T_away)
            hidden.append(0.0)
        sim.scale_lights(0.45 if lighting_change and s > 2 / 3 else 1.0)
        frames.append(sim.render("standalone", noise=False))
        poses.append(invert(sim.T_world_camera("standalone")) @ T_world_obj)
        occluded.append(occ)
    camera = sim.camera_model("standalone")
    sim.close()
    return ModelSequence(
        prop,
        seed,
        np.array(frames),
        np.array(poses),
        np.array(occluded),
        camera,
        np.array(hidden),
    )
