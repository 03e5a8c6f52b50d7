"""Camera calibration against rendering: projected prop outlines lie on their masks.

K from MuJoCo's fovy and T_world_cam from the MuJoCo camera (envs.cameras),
projected with servo's CameraModel, must reproduce the rendered segmentation
of every prop within 1 px, for the hand and stand-alone cameras, at several
prop poses and two resolutions.
"""

import numpy as np
import pytest

from envs.assets import prop_catalog
from envs.config import PropPlacement, SceneConfig
from envs.sim import Simulation
from servo.geometry.se3 import invert, transform_points

pytestmark = pytest.mark.render

POSES = [(-0.2, 0.0, 0.3), (-0.14, 0.09, -0.8), (-0.24, -0.07, 1.9)]
RESOLUTIONS = [(320, 240), (640, 480)]


def surface_outline_points(spec: dict) -> np.ndarray:
    """Points (N, 3) in the object frame whose projections' convex hull is the silhouette."""
    if spec["shape"] == "box":
        half = np.asarray(spec["size_m"]) / 2
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return signs * half
    r, h = spec["size_m"]
    a = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    ring = np.column_stack([r * np.cos(a), r * np.sin(a)])
    return np.vstack([np.column_stack([ring, np.full(a.size, z)]) for z in (-h / 2, h / 2)])


def convex_hull(points_2d: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull (monotone chain) of (N, 2) points."""
    pts = sorted(map(tuple, points_2d))

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def rasterise(hull: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: pixel centres inside the convex polygon ``hull`` (CCW, in px)."""
    inside = np.zeros((height, width), bool)
    u0, v0 = np.maximum(np.floor(hull.min(axis=0)).astype(int) - 1, 0)
    u1, v1 = np.minimum(np.ceil(hull.max(axis=0)).astype(int) + 2, (width, height))
    v, u = np.mgrid[v0:v1, u0:u1].astype(float)
    pix = np.stack([u.ravel(), v.ravel()], axis=1)
    a, edge = hull, np.roll(hull, -1, axis=0) - hull
    cross = edge[:, 0] * (pix[:, None, 1] - a[:, 1]) - edge[:, 1] * (pix[:, None, 0] - a[:, 0])
    inside[v0:v1, u0:u1] = np.all(cross >= 0, axis=1).reshape(v.shape)
    return inside


def distance_to_outline(pixels: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Distance [px] of each pixel centre (N, 2) to the polygon's boundary."""
    a, edge = hull, np.roll(hull, -1, axis=0) - hull
    rel = pixels[:, None, :] - a[None]
    t = np.clip(np.einsum("pek,ek->pe", rel, edge) / np.einsum("ek,ek->e", edge, edge), 0, 1)
    closest = a[None] + t[..., None] * edge[None]
    return np.linalg.norm(pixels[:, None, :] - closest, axis=2).min(axis=1)


@pytest.mark.parametrize("name", sorted(prop_catalog()))
def test_projected_outline_matches_segmentation(name):
    spec = prop_catalog()[name]
    for width, height in RESOLUTIONS:
        sim = Simulation(
            SceneConfig(
                scene="pedestal",
                props=(PropPlacement(name),),
                camera_width=width,
                camera_height=height,
            ),
            observe_cameras=(),
        )
        for x, y, yaw in POSES:
            sim.config = SceneConfig(
                scene="pedestal",
                props=(PropPlacement(name, x, y, yaw),),
                camera_width=width,
                camera_height=height,
            )
            sim.reset(0)
            for camera in ("hand", "standalone"):
                cam = sim.camera_model(camera)
                T_cam_obj = invert(sim.T_world_camera(camera)) @ sim.T_world_prop(name)
                uv = cam.project(transform_points(T_cam_obj, surface_outline_points(spec)))
                assert cam.in_image(uv, margin=2).all(), (name, camera, "prop not in view")
                hull = convex_hull(uv)
                inside = rasterise(hull, width, height)
                mask = sim.segmentation(camera) == 0
                case = (name, camera, width, (x, y, yaw))
                assert mask.sum() > 150, case
                vm, um = np.nonzero(mask ^ inside)
                dist = distance_to_outline(np.column_stack([um, vm]).astype(float), hull)
                assert dist.max(initial=0.0) <= 1.0, case
                # First moments agree far better than a pixel: a half-pixel
                # convention error or a wrong focal length would show here.
                vv, uu = np.nonzero(mask)
                vi, ui = np.nonzero(inside)
                assert abs(uu.mean() - ui.mean()) < 0.25, case
                assert abs(vv.mean() - vi.mean()) < 0.25, case
        sim.close()


def test_opencv_axes_conversion_is_a_proper_rotation():
    from envs.cameras import opencv_from_mujoco_rotation

    R = opencv_from_mujoco_rotation(np.eye(3))
    np.testing.assert_array_equal(R, np.diag([1.0, -1.0, -1.0]))
    assert np.linalg.det(R) == pytest.approx(1.0)
