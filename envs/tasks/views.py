"""Rendered views of a prop at known poses, for appearance-based training [004 §5.2].

The prop stands on the living-room table; the stand-alone camera (60° fovy,
320 x 240, like the hand camera) looks at its centre from an azimuth,
elevation and distance, so the object's centre falls on the principal point.
Grids: ``baseline`` is the paper's 96 views (8 rotations for each of 3
elevations at 4 depths), ``dense`` 24 x 4 x 6 = 576, ``mission`` the dense
grid extended to the views the fetch mission initialises the pose from
(the hand camera 0.33-0.38 m from the object, 65-83° above the table, at the
end of the transport): 24 x 6 x 7 = 1008. ``random_views`` draws held-out
poses in the baseline grid's ranges (or given ones), optionally off-centre
(the camera aims beside the object) as the robot sees it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import invert, look_at, so3_exp, transform_points
from servo.objects import object_model

ELEVATION_DEG = (20.0, 60.0)  # range of the camera's elevation above the table
DISTANCE_M = (0.4, 1.2)
GRIDS = {
    "baseline": (8, (25.0, 40.0, 55.0), (0.4, 0.6, 0.85, 1.2)),
    "dense": (24, (22.0, 34.0, 46.0, 58.0), (0.4, 0.5, 0.62, 0.76, 0.95, 1.2)),
    "mission": (
        24,
        (22.0, 34.0, 46.0, 58.0, 70.0, 82.0),
        (0.3, 0.4, 0.5, 0.62, 0.76, 0.95, 1.2),
    ),
}
# where the fetch mission initialises the pose: elevation [deg] and distance [m]
MISSION_INIT_ELEVATION_DEG = (65.0, 83.0)
MISSION_INIT_DISTANCE_M = (0.33, 0.38)


@dataclass(frozen=True)
class Views:
    """Images (N, H, W, 3) uint8, T_cam_obj (N, 4, 4), windows (N, 4): projected boxes."""

    prop: str
    images: np.ndarray
    T_cam_obj: np.ndarray
    windows: np.ndarray
    camera: CameraModel
    T_world_cam: np.ndarray  # (N, 4, 4): the camera poses (world z is up)


def _window(camera: CameraModel, prop: str, T_cam_obj: np.ndarray) -> np.ndarray:
    """Bounding box (u0, v0, w, h) [px] of the projected object (the detector's window)."""
    uv = camera.project(transform_points(T_cam_obj, object_model(prop).outline_points(16)))
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])


def render_views(prop: str, spec: list, seed: int = 0, progress: bool = False) -> Views:
    """Render ``spec``, per view (azimuth [rad], elevation [rad], distance [m], aim (2,) [m]
    [, roll [rad]]).

    The aim offset moves the point the camera looks at sideways and up
    (camera x, y at the object), so the object appears off-centre; the roll
    turns the camera about its optical axis. ``progress``: a progress bar (stderr).
    """
    object_model(prop)  # names an unknown prop
    sim = Simulation(
        SceneConfig(props=(PropPlacement(prop, 0.0, 0.0, 0.0),)), observe_cameras=("standalone",)
    )
    sim.reset(seed)
    T_world_obj = sim.T_world_prop(prop)
    centre = T_world_obj[:3, 3]
    images, poses, windows, cams = [], [], [], []
    for view in tqdm(spec, desc=f"rendering {prop} views", disable=not progress):
        az, el, dist, aim = view[:4]
        roll = view[4] if len(view) > 4 else 0.0
        eye = centre + dist * np.array(
            [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
        )
        T0 = look_at(eye, centre)
        target = centre + T0[:3, 0] * aim[0] + T0[:3, 1] * aim[1]
        T_world_cam = look_at(eye, target)
        T_world_cam[:3, :3] = T_world_cam[:3, :3] @ so3_exp(np.array([0.0, 0.0, roll]))
        sim.place_camera("standalone", T_world_cam, fovy_deg=60.0)
        images.append(sim.render("standalone", noise=False))
        T = invert(sim.T_world_camera("standalone")) @ T_world_obj
        poses.append(T)
        cams.append(sim.T_world_camera("standalone"))
        windows.append(_window(sim.camera_model("standalone"), prop, T))
    camera = sim.camera_model("standalone")
    sim.close()
    return Views(prop, np.array(images), np.array(poses), np.array(windows), camera, np.array(cams))


def grid_spec(grid: str) -> tuple:
    """(azimuths, elevations [deg], distances [m]) of the training grid named ``grid``."""
    if grid not in GRIDS:
        raise ConfigError(f"unknown grid '{grid}'; grids: {', '.join(GRIDS)}")
    return GRIDS[grid]


def grid_views(prop: str, grid: str = "baseline", progress: bool = False) -> Views:
    """The training grid ``baseline`` (96 views), ``dense`` (576) or ``mission`` (1008)."""
    n_az, elevations, distances = grid_spec(grid)
    spec = [
        (2 * math.pi * i / n_az, math.radians(el), d, (0.0, 0.0))
        for d in distances
        for el in elevations
        for i in range(n_az)
    ]
    return render_views(prop, spec, progress=progress)


def random_views(
    prop: str,
    n: int,
    seed: int,
    off_centre_m: float = 0.0,
    roll_rad: float = 0.0,
    elevation_deg: tuple[float, float] | None = None,
    distance_m: tuple[float, float] = DISTANCE_M,
) -> Views:
    """``n`` held-out views at random azimuth, elevation, distance and roll (seeded).

    Elevations [deg] within ``elevation_deg`` (default: the baseline grid's),
    distances [m] within ``distance_m``.
    """
    rng = np.random.default_rng([seed, 52])
    lo_el, hi_el = elevation_deg or (GRIDS["baseline"][1][0], GRIDS["baseline"][1][-1])
    spec = [
        (
            rng.uniform(0, 2 * math.pi),
            math.radians(rng.uniform(lo_el, hi_el)),
            rng.uniform(*distance_m),
            tuple(rng.uniform(-off_centre_m, off_centre_m, 2)),
            rng.uniform(-roll_rad, roll_rad),
        )
        for _ in range(n)
    ]
    return render_views(prop, spec, seed)
