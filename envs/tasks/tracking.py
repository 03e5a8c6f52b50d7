"""Rendered 2-D tracking sequences with ground truth [004 §4.5].

Three sensor/object configurations in the living room, seen by the hand
camera: ``static_sensor`` (the robot still, the target pushed around the
table), ``moving_sensor`` (the base drives and turns, the target still) and
``moving_both``. Every sequence has an occlusion (the cleaner bottle slides
between camera and target), a same-coloured distractor (the pasta box)
crossing near the target, and the target leaving the field of view for
several frames (it slides out, or the base turns away). Moving props are
placed kinematically every frame. Ground truth: the projection of the
target's centre and whether it is inside the image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from servo.geometry.se3 import invert, transform_points
from servo.interfaces import Command
from servo.objects import object_model

CONFIGURATIONS = ("static_sensor", "moving_sensor", "moving_both")
MIN_DEPTH_M = 0.05  # nearer than this the target counts as behind the camera [m]
TARGET, DISTRACTOR, OCCLUDER = "rice_package", "pasta_box", "cleaner_bottle"


@dataclass
class Sequence:
    """Frames (N, H, W, 3) uint8, ground-truth centre (N, 2) [px], in-image flags (N,)."""

    configuration: str
    seed: int
    frames: np.ndarray
    centre: np.ndarray
    visible: np.ndarray
    target_box: np.ndarray  # (N, 4) projected bounding box (u0, v0, w, h) of the target


def render_sequence(configuration: str, seed: int, n_frames: int = 150) -> Sequence:
    """Render one seeded sequence of the given configuration."""
    if configuration not in CONFIGURATIONS:
        raise ValueError(
            f"unknown configuration '{configuration}'; configurations: {', '.join(CONFIGURATIONS)}"
        )
    rng = np.random.default_rng([seed, CONFIGURATIONS.index(configuration)])
    moving_object = configuration != "moving_sensor"
    moving_sensor = configuration != "static_sensor"
    target0 = np.array([-0.2 + rng.uniform(-0.05, 0.05), rng.uniform(-0.1, 0.1)])
    yaw0 = -math.pi / 2 + rng.uniform(-0.4, 0.4)
    props = (
        PropPlacement(TARGET, *target0, yaw0),
        PropPlacement(DISTRACTOR, 0.25, 0.45, 0.0),
        PropPlacement(OCCLUDER, 0.25, -0.45, 0.0),
        PropPlacement("soup_can", 0.25, 0.0, 0.0),
    )
    start = (2.2 - rng.uniform(1.0, 1.3), rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05))
    sim = Simulation(SceneConfig(props=props, robot_start=start), observe_cameras=("hand",))
    sim.reset(seed)
    # Tilt the hand camera down onto the table (about 20 deg), arm only.
    for _ in range(12):
        sim.step(Command(arm_twist=np.array([0, 0, 0, -0.03, 0, 0])))
    T_out = rng.uniform(0.55, 0.75) * n_frames  # when the target is out of view
    occl = rng.uniform(0.2, 0.35) * n_frames  # when the occluder passes
    cross = rng.uniform(0.4, 0.5) * n_frames  # when the distractor passes
    speed = rng.uniform(0.6, 1.0)
    frames, centre, visible, boxes = [], [], [], []
    cam = sim.camera_model("hand")
    target_model = object_model(TARGET)
    for k in range(n_frames):
        t = k / n_frames
        xy, yaw, lift = target0.copy(), yaw0, 0.0
        if moving_object:  # a smooth push around the table
            xy += speed * np.array(
                [0.04 * math.sin(2 * math.pi * 1.5 * t), 0.10 * math.sin(2 * math.pi * t)]
            )
            yaw += 0.5 * math.sin(2 * math.pi * 0.7 * t)
            if not moving_sensor:  # picked up out of view for a while, then put back
                x = float(np.clip(1.0 - abs(k - T_out) / (0.15 * n_frames), 0.0, 1.0))
                lift = 0.6 * min(1.0, 2.0 * x) ** 2 * (3 - 2 * min(1.0, 2.0 * x)) / 1.0
        sim.set_prop_pose(TARGET, xy, yaw, lift)
        occ_y = target0[1] - 0.35 + 0.7 * np.clip((k - occl) / (0.2 * n_frames), 0, 1)
        sim.set_prop_pose(OCCLUDER, (target0[0] - 0.17, occ_y), 0.3)
        dis_y = target0[1] + 0.35 - 0.7 * np.clip((k - cross) / (0.2 * n_frames), 0, 1)
        sim.set_prop_pose(DISTRACTOR, (target0[0] + 0.12, dis_y), -math.pi / 2)
        base = np.zeros(3)
        if moving_sensor:  # creep forward, sway, and once turn away from the table and back
            x = (k - T_out) / (0.1 * n_frames)
            pulse = -x * math.exp(-x * x / 2)  # turns by about 1.2 rad and back
            base[0] = 0.04 * speed
            base[2] = 0.25 * speed * math.sin(2 * math.pi * 2 * t) + 1.95 * pulse
        obs = sim.step(Command(base_twist=base))
        T_cam_obj = invert(sim.T_world_camera("hand")) @ sim.T_world_prop(TARGET)
        (uv,), (in_front,) = cam.project_masked(T_cam_obj[:3, 3][None], near=MIN_DEPTH_M)
        uv = uv if in_front else np.array([np.nan, np.nan])
        puv, pts_in_front = cam.project_masked(
            transform_points(T_cam_obj, target_model.outline_points()), near=MIN_DEPTH_M
        )
        if np.all(pts_in_front):
            lo, hi = puv.min(axis=0), puv.max(axis=0)
            boxes.append([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])
        else:
            boxes.append([np.nan] * 4)
        frames.append(obs.frames["hand"].image)
        centre.append(uv)
        visible.append(bool(in_front and cam.in_image(uv[None], margin=3)[0]))
    sim.close()
    return Sequence(
        configuration, seed, np.array(frames), np.array(centre), np.array(visible), np.array(boxes)
    )
