"""The capture studio (papers 000, 001): a person driven by motion capture, seen by a camera ring.

The person is dm_control's humanoid_CMU (56 hinges and a free root, capsule
geometry) dressed in textured clothes — a checked shirt, speckled trousers,
skin, dark shoes — so that colour matching and optical flow find structure.
It is posed kinematically from motion clips (envs/motion.py): no dynamics
run, the joint positions are set and the kinematics computed. ``n_cameras``
static cameras stand at equal angles on a circle around the capture area,
all at the same height and distance and looking at its centre, at 320×240
by default [001 §4]; the background is a textured floor and walls.
Lights cast no shadows (rendering is the floor of the testbed's speed).

Ground truth for evaluation only: silhouettes from segmentation renders,
the joints' 3-D positions, and whether a point lies inside the body.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from envs import rendering
from envs.cameras import camera_model, camera_pose_world, mujoco_from_opencv_rotation
from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.geometry.se3 import look_at
from servo.human.common.body import JOINT_BODIES, BodyModel, quat_to_matrix
from servo.interfaces import CameraFrame, HumanPose, TrackStatus

HUMANOID_XML = "humanoid_CMU.xml"  # dm_control.suite's model
# Clothing by body name prefix (after an optional l/r side letter).
CLOTHES = {
    "shirt": ("root", "lowerback", "upperback", "thorax", "clavicle", "humerus", "hipjoint"),
    "trousers": ("femur", "tibia"),
    "skin": ("radius", "wrist", "hand", "fingers", "thumb", "lowerneck", "upperneck", "head"),
    "shoes": ("foot", "toes"),
}


@dataclass(frozen=True)
class StudioConfig:
    """The camera ring and image size.

    Attributes:
        n_cameras: cameras on the ring (>= 2).
        width, height: image size [px].
        radius_m: horizontal distance of every camera from the centre [m].
        camera_height_m: camera height above the floor [m].
        target_m: the point every camera looks at [m].
        fovy_deg: vertical field of view [deg].
        first_azimuth_deg: azimuth of camera 0 (the others follow at 360/n).
        pixel_noise: std of the Gaussian pixel noise of every view [grey levels].
        stereo_baseline_m, stereo_disparity_noise_px: the stereo head a depth view
            stands for: its baseline [m] and disparity noise [px] (depth noise grows
            with the square of the distance).
        seed: seeds the pixel and depth noise.
    """

    n_cameras: int = 8
    width: int = 320
    height: int = 240
    radius_m: float = 3.0
    camera_height_m: float = 1.7
    target_m: tuple[float, float, float] = (0.0, 0.0, 0.9)
    fovy_deg: float = 42.0
    first_azimuth_deg: float = 10.0
    pixel_noise: float = 2.0
    stereo_baseline_m: float = 0.12
    stereo_disparity_noise_px: float = 0.1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_cameras < 2:
            raise ConfigError(f"StudioConfig.n_cameras must be >= 2, got {self.n_cameras}")
        if not (16 <= self.width <= 4096 and 16 <= self.height <= 4096):
            raise ConfigError(f"StudioConfig: image size {self.width}x{self.height} out of range")
        if not (1.0 <= self.radius_m <= 4.5 and 0.2 <= self.camera_height_m <= 3.5):
            raise ConfigError(
                "StudioConfig: radius_m in [1, 4.5] and camera_height_m in [0.2, 3.5] required "
                f"(the walls stand at 5 m), got {self.radius_m}, {self.camera_height_m}"
            )
        if not 0.0 <= self.pixel_noise <= 50.0:
            raise ConfigError(
                f"StudioConfig.pixel_noise must be in [0, 50] grey levels, got {self.pixel_noise}"
            )
        if self.stereo_baseline_m <= 0 or not 0 <= self.stereo_disparity_noise_px <= 5:
            raise ConfigError(
                "StudioConfig: stereo_baseline_m > 0 and stereo_disparity_noise_px in [0, 5] "
                f"required, got {self.stereo_baseline_m}, {self.stereo_disparity_noise_px}"
            )
        if not 10.0 <= self.fovy_deg <= 120.0:
            raise ConfigError(f"StudioConfig.fovy_deg must be in [10, 120], got {self.fovy_deg}")


def _add(parent: ET.Element, tag: str, **attrs) -> ET.Element:
    """A child element; tuples become space-separated MJCF vectors."""

    def text(v):
        if isinstance(v, (tuple, list, np.ndarray)):
            return " ".join(f"{float(x):.12g}" for x in v)
        return str(v).lower() if isinstance(v, bool) else str(v)

    return ET.SubElement(parent, tag, {k: text(v) for k, v in attrs.items()})


# The clothes' textures (MuJoCo builtin cube textures, 64 x 64): structure for colour
# matching and optical flow.
CLOTHING_TEXTURES = {
    "shirt": dict(builtin="checker", rgb1=(0.15, 0.3, 0.7), rgb2=(0.75, 0.8, 0.9),
                  mark="random", random=0.03, markrgb=(0.9, 0.2, 0.2)),
    # denim: a studio dresses its actor to stand out from the floor (grey-brown
    # trousers on the grey tiles lost up to 13 % of a view's silhouette)
    "trousers": dict(builtin="flat", rgb1=(0.12, 0.17, 0.38), mark="random", random=0.25,
                     markrgb=(0.35, 0.42, 0.62)),
    "skin": dict(builtin="flat", rgb1=(0.85, 0.64, 0.5), mark="random", random=0.08,
                 markrgb=(0.65, 0.45, 0.35)),
    "shoes": dict(builtin="flat", rgb1=(0.08, 0.08, 0.08), mark="random", random=0.1,
                  markrgb=(0.4, 0.4, 0.4)),
}  # fmt: skip


def clothing_of(body_name: str) -> str:
    """The clothing (a CLOTHING_TEXTURES key) of a humanoid_CMU body."""
    stems = (body_name, body_name[1:]) if body_name[:1] in ("l", "r") else (body_name,)
    cloth = next((c for c, parts in CLOTHES.items() if any(s in parts for s in stems)), None)
    if cloth is None:
        raise ConfigError(f"humanoid body '{body_name}' has no clothing assigned")
    return cloth


def _dress(root: ET.Element) -> None:
    """Clothing textures and materials on the humanoid's geoms; the studio's floor and walls."""
    a = root.find("asset")
    if a is None:
        a = _add(root, "asset")
    for name, spec in CLOTHING_TEXTURES.items():
        _add(a, "texture", name=name, type="cube", width=64, height=64, **spec)
        _add(a, "material", name=name, texture=name, texrepeat=(2, 2), specular=0.1,
             shininess=0.1)  # fmt: skip
    _add(a, "texture", name="studio_floor", type="2d", builtin="checker", width=512, height=512,
         rgb1=(0.55, 0.52, 0.48), rgb2=(0.45, 0.43, 0.4), mark="random", random=0.02,
         markrgb=(0.3, 0.3, 0.3))  # fmt: skip
    _add(a, "texture", name="studio_wall", type="2d", builtin="gradient", width=512, height=512,
         rgb1=(0.6, 0.65, 0.6), rgb2=(0.35, 0.4, 0.45), mark="random", random=0.01,
         markrgb=(0.2, 0.25, 0.2))  # fmt: skip
    _add(a, "material", name="studio_floor", texture="studio_floor", texrepeat=(6, 6))
    _add(a, "material", name="studio_wall", texture="studio_wall", texrepeat=(3, 1))
    for inc in root.findall("include"):
        if "skybox" in inc.get("file", ""):
            root.remove(inc)  # the walls hide the sky; its 800x4800 texture costs render time
    wb = root.find("worldbody")
    for body in wb.iter("body"):
        cloth = clothing_of(body.get("name"))
        for geom in body.findall("geom"):
            if geom.get("name") not in ("leye", "reye"):
                geom.set("material", cloth)
    for child in list(wb):
        if child.tag in ("geom", "light", "camera"):
            wb.remove(child)  # the suite's floor, tracking light and cameras
    _add(wb, "geom", name="studio_floor", type="plane", size=(5, 5, 0.1),
         material="studio_floor", contype=0, conaffinity=0)  # fmt: skip
    for k in range(8):  # an octagon of walls at 5 m
        yaw = k * math.pi / 4
        _add(wb, "geom", name=f"studio_wall{k}", type="box", size=(0.05, 2.1, 1.6),
             pos=(5 * math.cos(yaw), 5 * math.sin(yaw), 1.6), euler=(0, 0, math.degrees(yaw)),
             material="studio_wall", contype=0, conaffinity=0)  # fmt: skip
    for k, (x, y) in enumerate(((2.5, 2.5), (-2.5, 2.5), (-2.5, -2.5), (2.5, -2.5))):
        _add(wb, "light", name=f"studio_light{k}", pos=(x, y, 3.5), dir=(-x, -y, -3.0),
             diffuse=(0.45, 0.45, 0.45), castshadow=False)  # fmt: skip
    visual = root.find("visual")
    if visual is None:
        visual = _add(root, "visual")
    _add(visual, "headlight", ambient=(0.35, 0.35, 0.35), diffuse=(0.2, 0.2, 0.2))
    # no multisampling (4x MSAA costs the CPU renderer ~2x) and capsules of 16 x 8
    # facets rather than 28 x 16 (their outline 2 % inside the true one)
    _add(visual, "quality", offsamples=0, numslices=16, numstacks=8)


class CaptureStudio:
    """The person and the camera ring; pose it, render its views, read the ground truth."""

    def __init__(self, config: StudioConfig | None = None) -> None:
        from dm_control import mujoco as dm_mujoco
        from dm_control.suite import common

        self.config = c = config or StudioConfig()
        root = ET.fromstring(common.read_model(HUMANOID_XML))
        _dress(root)
        target = np.array(c.target_m, dtype=float)
        for k in range(c.n_cameras):
            az = math.radians(c.first_azimuth_deg) + 2 * math.pi * k / c.n_cameras
            eye = np.array([c.radius_m * math.cos(az), c.radius_m * math.sin(az),
                            c.camera_height_m])  # fmt: skip
            R_mj = mujoco_from_opencv_rotation(look_at(eye, target)[:3, :3])
            _add(root.find("worldbody"), "camera", name=f"cam{k}", pos=eye, fovy=c.fovy_deg,
                 xyaxes=np.concatenate([R_mj[:, 0], R_mj[:, 1]]))  # fmt: skip
        xml = ET.tostring(root, encoding="unicode")
        self.physics = dm_mujoco.Physics.from_xml_string(xml, common.ASSETS)
        self.model: mujoco.MjModel = self.physics.model.ptr
        self.data: mujoco.MjData = self.physics.data.ptr
        m = self.model
        self.camera_names = tuple(f"cam{k}" for k in range(c.n_cameras))
        self._cam_ids = [m.camera(n).id for n in self.camera_names]
        self._body_geoms = np.array(
            [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and m.geom_rgba[g, 3] > 0]
        )
        self._joint_body_ids = np.array([m.body(n).id for n in JOINT_BODIES])
        self._renderers = rendering.RendererPool(m)
        self._noise = np.random.default_rng([c.seed, 0xCA9])
        self.set_pose(self.model.qpos0.copy())

    # ----------------------------------------------------------------- posing
    def set_pose(self, qpos: np.ndarray) -> None:
        """Pose the person: qpos (nq,) of humanoid_CMU; kinematics only."""
        q = np.asarray(qpos, dtype=float)
        if q.shape != (self.model.nq,) or not np.all(np.isfinite(q)):
            raise ConfigError(
                f"set_pose: qpos must be finite with shape ({self.model.nq},), got {q.shape}"
            )
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    # ------------------------------------------------------------------ views
    def camera(self, name: str) -> CameraModel:
        cam = self._cam_id(name)
        return camera_model(self.model, cam, self.config.width, self.config.height)

    def T_world_cam(self, name: str) -> np.ndarray:
        """Calibrated OpenCV pose (4, 4) of camera ``name`` in the world."""
        return camera_pose_world(self.data, self._cam_id(name))

    def render(self, name: str, noise: bool = True) -> np.ndarray:
        """(H, W, 3) uint8 RGB view of camera ``name`` of the current pose (with pixel noise)."""
        c = self.config
        img = self._renderers.render(self.data, self._cam_id(name), c.width, c.height)
        if noise and c.pixel_noise > 0:
            img = np.clip(img + self._noise.normal(0.0, c.pixel_noise, img.shape), 0, 255)
            img = img.astype(np.uint8)
        return img

    def depth(self, name: str, noise: bool = True) -> np.ndarray:
        """(H, W) float depth [m] along the optical axis of camera ``name``, as a stereo
        head there would measure it: the renderer's depth with Gaussian noise of std
        z² σ_d / (f b) (disparity noise ``stereo_disparity_noise_px`` over the
        ``stereo_baseline_m`` baseline); inf where nothing is seen."""
        c = self.config
        z = self._renderers.render(self.data, self._cam_id(name), c.width, c.height, depth=True)
        z = np.where(z < 0.99 * self.model.vis.map.zfar * self.model.stat.extent, z, np.inf)
        if noise and c.stereo_disparity_noise_px > 0:
            f = self.camera(name).fx
            sigma = z**2 * c.stereo_disparity_noise_px / (f * c.stereo_baseline_m)
            finite = np.isfinite(z)
            z[finite] += self._noise.normal(0.0, 1.0, int(finite.sum())) * sigma[finite]
        return z

    def empty_depth(self, name: str, n_frames: int = 5) -> np.ndarray:
        """(n_frames, H, W) depths of the empty studio from camera ``name`` (the person sent
        under the floor), for a depth background model; the pose is restored."""
        q = self.data.qpos.copy()
        away = q.copy()
        away[:3] = (0.0, 0.0, -5.0)
        self.set_pose(away)
        try:
            return np.stack([self.depth(name) for _ in range(n_frames)])
        finally:
            self.set_pose(q)

    def empty_views(self, n_frames: int = 5) -> dict[str, np.ndarray]:
        """name -> (n_frames, H, W, 3) views of the empty studio (the person sent under the
        floor), for background models; the pose is restored afterwards."""
        q = self.data.qpos.copy()
        away = q.copy()
        away[:3] = (0.0, 0.0, -5.0)
        self.set_pose(away)
        try:
            return {
                n: np.stack([self.render(n) for _ in range(n_frames)]) for n in self.camera_names
            }
        finally:
            self.set_pose(q)

    def frames(
        self, t: float = 0.0, cameras: tuple[str, ...] | None = None, depth: bool = False
    ) -> dict:
        """Calibrated views: name -> CameraFrame (T_base_cam is the world pose here), with
        the stereo depth of each view when ``depth``."""
        return {
            n: CameraFrame(
                n,
                self.render(n),
                self.camera(n),
                self.T_world_cam(n),
                t,
                depth=self.depth(n) if depth else None,
            )  # fmt: skip
            for n in (cameras or self.camera_names)
        }

    def _cam_id(self, name: str) -> int:
        if name not in self.camera_names:
            raise ConfigError(
                f"unknown studio camera '{name}'; cameras: {', '.join(self.camera_names)}"
            )
        return self._cam_ids[self.camera_names.index(name)]

    # ----------------------------------------------------------- ground truth
    def silhouette(self, name: str) -> np.ndarray:
        """(H, W) bool: pixels where the person is seen (segmentation render)."""
        c = self.config
        seg = self._renderers.render(
            self.data, self._cam_id(name), c.width, c.height, segmentation=True
        )
        is_geom = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
        return is_geom & np.isin(seg[..., 0], self._body_geoms)

    def joint_positions(self) -> np.ndarray:
        """(15, 3) world positions [m] of the JOINT_BODIES' joint centres."""
        return self.data.xpos[self._joint_body_ids].copy()

    def inside_body(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) bool: which points (N, 3) [m] lie inside the person's geometry."""
        P = np.asarray(points_world, dtype=float).reshape(-1, 3)
        inside = np.zeros(len(P), dtype=bool)
        m, d = self.model, self.data
        for g in self._body_geoms:
            R, c, size = d.geom_xmat[g].reshape(3, 3), d.geom_xpos[g], m.geom_size[g]
            reach = size[0] + (size[1] if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE else
                               max(size[:3]))  # fmt: skip
            near = np.flatnonzero(np.max(np.abs(P - c), axis=1) <= reach)
            if len(near) == 0:
                continue
            local = (P[near] - c) @ R  # R^T (p - c)
            kind = m.geom_type[g]
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                z = np.clip(local[:, 2], -size[1], size[1])
                hit = np.linalg.norm(local - np.column_stack([0 * z, 0 * z, z]), axis=1) <= size[0]
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                hit = np.linalg.norm(local, axis=1) <= size[0]
            elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                hit = np.sum((local / size[:3]) ** 2, axis=1) <= 1.0
            elif kind == mujoco.mjtGeom.mjGEOM_BOX:
                hit = np.all(np.abs(local) <= size[:3], axis=1)
            else:
                raise ConfigError(f"inside_body: geom type {kind} not supported")
            inside[near[hit]] = True
        return inside

    def body_model(self) -> BodyModel:
        """The person's kinematic tree and capsules for a tracker (humanoid_body_model)."""
        return humanoid_body_model(self.model)

    def close(self) -> None:
        self._renderers.close()


class OracleHumanTracker:
    """The HumanTracker protocol from the studio's ground truth (for evaluation baselines).

    Reports the 56 hinge angles [rad] (qpos[7:]) and the JOINT_BODIES' 3-D
    positions [m] of the pose the studio was last set to; the frames are
    not looked at.
    """

    def __init__(self, studio: CaptureStudio) -> None:
        self.studio = studio

    def update(self, frames: dict) -> HumanPose:
        q = self.studio.data.qpos
        positions = self.studio.joint_positions()
        return HumanPose(q[7:].copy(), positions, TrackStatus.OK, JOINT_BODIES)


def humanoid_body_model(m: mujoco.MjModel) -> BodyModel:
    """The kinematic tree and capsules of a humanoid_CMU model ``m`` (the body geoms those
    of its visible geoms) for a tracker (servo.human.BodyModel).

    The model's geometry, as a tracker adapted to the actor would have
    it [001 §5], never the simulation's state. Spheres become
    capsules of zero length; an ellipsoid (the flat hands) a capsule
    along its longest semi-axis, its radius the geometric mean of the
    other two.
    """
    geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and m.geom_rgba[g, 3] > 0]
    bodies = range(1, m.nbody)
    ends, radius, owner = [], [], []
    for g in geoms:
        R, p, size = quat_to_matrix(m.geom_quat[g]), m.geom_pos[g], m.geom_size[g]
        kind = m.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half, r = R[:, 2] * size[1], size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            half, r = np.zeros(3), size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            k = int(np.argmax(size[:3]))
            small = np.sort(size[:3])[:2]
            r = float(np.sqrt(small[0] * small[1]))  # a flat hand: the mean thickness
            half = R[:, k] * max(size[k] - r, 0.0)
        else:
            raise ConfigError(f"body_model: geom type {kind} not supported")
        ends.append([p - half, p + half])
        radius.append(r)
        owner.append(m.geom_bodyid[g] - 1)
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    return BodyModel(
        body_names=tuple(m.body(b).name for b in bodies),
        parent=np.array([m.body_parentid[b] - 1 for b in bodies]),
        offset_pos=m.body_pos[1:].copy(),
        offset_rot=np.array([quat_to_matrix(m.body_quat[b]) for b in bodies]),
        joint_names=tuple(m.joint(j).name for j in hinges),
        joint_body=np.array([m.jnt_bodyid[j] - 1 for j in hinges]),
        joint_axis=m.jnt_axis[hinges].copy(),
        joint_qadr=np.array([m.jnt_qposadr[j] for j in hinges]),
        joint_ref=m.qpos0[[m.jnt_qposadr[j] for j in hinges]].copy(),
        capsule_body=np.array(owner),
        capsule_ends=np.array(ends),
        capsule_radius=np.array(radius),
        nq=m.nq,
    )
