"""A ring of synthetic calibrated cameras for the multi-view tests."""

from __future__ import annotations

import numpy as np
import pytest

from servo.geometry.se3 import look_at
from servo.human.common.body import BodyModel
from servo.human.common.model_render import cast_views


@pytest.fixture(scope="session")
def camera_ring():
    """camera_ring(n, radius, height, target, phase) -> n OpenCV poses T_world_cam (4, 4)
    on a horizontal circle about the z axis, all looking at ``target``."""

    def ring(n, radius=3.0, height=1.5, target=(0.0, 0.0, 0.0), phase=0.0):
        target = np.asarray(target, dtype=float)
        poses = []
        for k in range(n):
            a = 2 * np.pi * k / n + phase
            eye = np.array([radius * np.cos(a), radius * np.sin(a), height])
            poses.append(look_at(eye, target))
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


def _arm_model(
    shoulder: dict | None = None,
    radii: tuple[float, float, float] = (0.12, 0.06, 0.05),
    arm_start_m: float = 0.04,
) -> BodyModel:
    """A torso (root), an upper arm on a shoulder of one hinge per ``shoulder`` entry
    (name -> axis; default y then z) and a forearm on an elbow (z); the capsules'
    ``radii`` [m] and the arm capsules starting ``arm_start_m`` from their joints."""
    shoulder = shoulder or {"shoulder_y": (0, 1.0, 0), "shoulder_z": (0, 0, 1.0)}
    n = len(shoulder) + 1
    eye = np.eye(3)
    arm = [[arm_start_m, 0, 0], [0.27, 0, 0]]
    return BodyModel(
        body_names=("root", "upper", "lower"),
        parent=np.array([-1, 0, 1]),
        offset_pos=np.array([[0, 0, 0], [0.2, 0, 0.25], [0.3, 0, 0]], float),
        offset_rot=np.array([eye, eye, eye]),
        joint_names=(*shoulder, "elbow"),
        joint_body=np.array([1] * len(shoulder) + [2]),
        joint_axis=np.array([*shoulder.values(), (0, 0, 1.0)], float),
        joint_qadr=np.arange(7, 7 + n),
        joint_ref=np.zeros(n),
        capsule_body=np.array([0, 1, 2]),
        capsule_ends=np.array([[[0, 0, -0.3], [0, 0, 0.3]], arm, arm], float),
        capsule_radius=np.array(radii),
        nq=7 + n,
    )


@pytest.fixture(scope="session")
def arm_model():
    """The builder of a small articulated arm (:func:`_arm_model`)."""
    return _arm_model


def _texture(body: np.ndarray, local: np.ndarray) -> np.ndarray:
    """A view-independent pattern fixed to each body: (N, 3) RGB from body-frame points."""
    x, y, z = local[:, 0], local[:, 1], local[:, 2]
    k = 1.0 + body
    return np.column_stack(
        [
            128 + 100 * np.sin(40 * x * k + 25 * z),
            128 + 100 * np.cos(35 * y + 30 * z * k),
            128 + 100 * np.sin(30 * (x + y) + 20 * k),
        ]
    )


def _images(model, q, poses, cam, texture=_texture):
    """Ray-cast RGB views (the pattern ``texture(body, local)`` on a grey background) and
    the exact silhouettes of the body model at q."""
    images, sils = [], []
    for geo in cast_views(model, q, [cam] * len(poses), poses):
        img = np.full((cam.height, cam.width, 3), 40.0)
        img[geo.pixels[:, 0], geo.pixels[:, 1]] = texture(geo.body, geo.local)
        images.append(np.clip(img, 0, 255).astype(np.uint8))
        sils.append(geo.mask)
    return images, sils


@pytest.fixture(scope="session")
def textured_arm():
    """(model(), images(model, q, poses, camera[, texture]) -> (images, silhouettes),
    texture(body, local)): a 3-part articulated body and its ray-cast renders with a
    pattern fixed to each body (view-independent: no shading)."""
    return _arm_model, _images, _texture


@pytest.fixture(scope="session")
def humanoid():
    """The capture studio person's body model (humanoid_CMU, no rendering) and its
    rest pose q (nq,): standing, arms out."""
    from envs.capture import CaptureStudio

    studio = CaptureStudio()
    model, q = studio.body_model(), studio.model.qpos0.copy()
    studio.close()
    return model, q


def _capsule_hull(model: BodyModel, q: np.ndarray, grid):
    """The exact volume of the body model at q as a VisualHull on ``grid``: the voxels
    whose centre lies inside a capsule."""
    from servo.human.common.hull import VisualHull

    ends, radius = model.capsules_world(q)
    P = grid.centres()
    inside = np.zeros(len(P), dtype=bool)
    for (a, b), r in zip(ends, radius, strict=True):
        lo, hi = np.minimum(a, b) - r, np.maximum(a, b) + r
        near = np.flatnonzero(np.all((P >= lo) & (P <= hi), axis=1))
        ab = b - a
        t = np.clip((P[near] - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0)
        d = np.linalg.norm(P[near] - (a + t[:, None] * ab), axis=1)
        inside[near[d <= r]] = True
    return VisualHull(grid, np.flatnonzero(inside))


@pytest.fixture(scope="session")
def capsule_hull():
    """capsule_hull(model, q, grid) -> VisualHull of the voxels inside the model's capsules."""
    return _capsule_hull


def _capsule_surface_points(ends, radius, per_capsule, rng):
    """Points on the outer surface of the union of capsules (C, 2, 3) with radii (C,):
    cylinders and end caps sampled, those inside another capsule dropped."""
    out = []
    for (a, b), r in zip(ends, radius, strict=True):
        axis = b - a
        length = np.linalg.norm(axis)
        n_cap = per_capsule // 3
        caps = rng.normal(size=(n_cap, 3))
        caps = r * caps / np.linalg.norm(caps, axis=1, keepdims=True)
        if length < 1e-6:
            out.append(a + caps)
            continue
        e = axis / length
        side = caps @ e
        out.append(np.where(side[:, None] >= 0, b + caps, a + caps))
        u = np.cross(e, [0.0, 0.0, 1.0] if abs(e[2]) < 0.9 else [1.0, 0, 0])
        u /= np.linalg.norm(u)
        v = np.cross(e, u)
        t = rng.uniform(0, 1, per_capsule)[:, None]
        th = rng.uniform(0, 2 * np.pi, per_capsule)[:, None]
        out.append(a + t * axis + r * (np.cos(th) * u + np.sin(th) * v))
    P = np.concatenate(out)
    a, ab = ends[:, 0], ends[:, 1] - ends[:, 0]
    t = np.clip(np.einsum("mcj,cj->mc", P[:, None] - a, ab)
                / np.maximum(np.einsum("cj,cj->c", ab, ab), 1e-12), 0, 1)  # fmt: skip
    depth = radius - np.linalg.norm(P[:, None] - (a + t[..., None] * ab), axis=2)
    return P[np.max(depth, axis=1) < 1e-4]  # on no capsule's inside


@pytest.fixture(scope="session")
def capsule_surface_points():
    """capsule_surface_points(ends (C, 2, 3), radius (C,), per_capsule, rng) -> points on
    the outer surface of the union of the capsules (what a depth camera would see)."""
    return _capsule_surface_points
