"""The household props as entities owning their MJCF subtrees, the dm_control way.

``Prop(name)`` loads a catalogue prop's model (models_mjcf/props/, its texture
and mesh checked); ``attach(arena, z)`` puts it into a scene's arena on a free
joint, after which its parts' full MJCF names are known. Once the scene is
compiled, ``bind(model, data)`` resolves its body, joint, geoms and texture,
and the methods place it, read its pose and velocity, and reach its texture.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from envs.assets import load_mjcf, model_path, prop_catalog
from servo.errors import ModelError
from servo.geometry.se3 import transform, yaw_quaternion


def load_prop(name: str) -> mjcf.RootElement:
    """The MJCF model of catalogue prop ``name`` with its texture and mesh checked."""
    catalog = prop_catalog()
    if name not in catalog:
        raise ModelError(f"unknown prop '{name}'; valid props: {', '.join(catalog)}")
    spec = catalog[name]
    model_path(spec["texture"])  # raises ModelError naming a missing texture
    return load_mjcf(model_path(spec["mjcf"]))


class Prop:
    """A catalogue prop in a scene.

    Attributes (after ``attach``): body, free_joint, visual_geom, collision_geom,
    texture: full MJCF names; spec: the catalogue entry (shape, size_m, mass_kg, ...).
    After ``bind``: body_id, qpos_adr, dof_adr, geom_ids (visual, collision), tex_id.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.mjcf_model = load_prop(name)
        self.spec: dict = prop_catalog()[name]

    @property
    def half_height(self) -> float:
        """Half the prop's height [m] (its object frame is at its centre)."""
        size = self.spec["size_m"]
        return 0.5 * (size[2] if self.spec["shape"] == "box" else size[1])

    def attach(self, arena: mjcf.RootElement, z: float) -> None:
        """Attach to the arena's world body on a free joint, its frame at height z [m]
        (the pose is set at reset)."""
        frame = arena.worldbody.attach(self.mjcf_model)
        joint = frame.add("freejoint", name=f"{self.name}_free")
        frame.pos = (0.0, 0.0, z)
        self.body = frame.full_identifier if frame.full_identifier else f"{self.name}/"
        self.free_joint = joint.full_identifier
        self.visual_geom = self.mjcf_model.find("geom", "visual").full_identifier
        self.collision_geom = self.mjcf_model.find("geom", "collision").full_identifier
        self.texture = self.mjcf_model.find("texture", self.name).full_identifier

    # ------------------------------------------------------ bound to a model
    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Resolve the parts in the compiled ``model``; act on ``data``."""
        m = self.model = model
        self.data = data
        self.body_id = m.body(self.body).id
        self.qpos_adr = m.jnt_qposadr[m.body_jntadr[self.body_id]]
        self.dof_adr = m.jnt_dofadr[m.body_jntadr[self.body_id]]
        self.geom_ids = (m.geom(self.visual_geom).id, m.geom(self.collision_geom).id)
        self.tex_id = m.texture(self.texture).id

    def set_upright(self, xyz, yaw: float) -> None:
        """Stand upright at rest: centre at xyz (3,) [m, world], turned by yaw [rad]."""
        adr, d = self.qpos_adr, self.data
        d.qpos[adr : adr + 3] = xyz
        d.qpos[adr + 3 : adr + 7] = yaw_quaternion(yaw)
        d.qvel[self.dof_adr : self.dof_adr + 6] = 0.0

    def set_pose(self, T_world_obj: np.ndarray) -> None:
        """Put at a 6-DOF pose (4, 4) (the velocity is left as it is)."""
        adr = self.qpos_adr
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, T_world_obj[:3, :3].reshape(-1))
        self.data.qpos[adr : adr + 3] = T_world_obj[:3, 3]
        self.data.qpos[adr + 3 : adr + 7] = quat

    def T_world_obj(self) -> np.ndarray:
        """Pose (4, 4) of the prop's object frame in the world."""
        b = self.body_id
        return transform(self.data.xmat[b].reshape(3, 3), self.data.xpos[b])

    def velocity(self) -> np.ndarray:
        """(6,) linear [m/s] and angular [rad/s] velocity, world frame."""
        res = np.zeros(6)
        mujoco.mj_objectVelocity(
            self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.body_id, res, 0
        )
        return np.concatenate([res[3:], res[:3]])

    def texture_view(self) -> np.ndarray:
        """The prop's texture atlas in the model, a writable (H, W, C) uint8 view."""
        m, t = self.model, self.tex_id
        h, w, c = m.tex_height[t], m.tex_width[t], m.tex_nchannel[t]
        adr = m.tex_adr[t]
        return m.tex_data[adr : adr + h * w * c].reshape(h, w, c)
