"""The simulation's ground truth: poses, segmentation, contacts (oracles and evaluation only).

:class:`GroundTruth` is the part of envs.sim.Simulation that reads the true state of
the scene, kept apart from what the robot senses (Simulation.observe) and does
(Simulation.step); a mixin over Simulation's model, data, robot, props and renderers.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from envs.cameras import camera_pose_world


@dataclass(frozen=True)
class Contact:
    """One active contact (ground truth): geom names, world position [m], normal force [N]."""

    geom1: str
    geom2: str
    pos: np.ndarray
    normal_force: float


class GroundTruth:
    """Ground-truth queries of a Simulation (see the module docstring)."""

    def T_world_base(self) -> np.ndarray:
        """Ground-truth pose (4, 4) of the robot's base frame in the world."""
        return self.robot.T_world_base()

    def T_world_camera(self, name: str) -> np.ndarray:
        """Ground-truth OpenCV camera pose (4, 4) in the world."""
        self._check_camera(name)
        return camera_pose_world(self.data, self.camera_ids[name])

    def T_world_prop(self, name: str) -> np.ndarray:
        """Ground-truth pose (4, 4) of a prop's object frame in the world."""
        return self._prop(name).T_world_obj()

    def T_world_tcp(self) -> np.ndarray:
        """Ground-truth pose (4, 4) of the tool centre point in the world."""
        return self.robot.T_world_tcp()

    @property
    def prop_names(self) -> tuple[str, ...]:
        return tuple(self.props)

    def segmentation(
        self, name: str, width: int | None = None, height: int | None = None
    ) -> np.ndarray:
        """(H, W) int: index into prop_names of the prop seen at each pixel, -1 elsewhere."""
        self._check_camera(name)
        w, h = self._image_size(name, width, height)
        seg = self._renderers.render(self.data, self.camera_ids[name], w, h, segmentation=True)
        geom_ids, obj_types = seg[..., 0], seg[..., 1]
        lut = np.full(self.model.ngeom + 1, -1, dtype=np.int32)
        for i, prop in enumerate(self.props.values()):
            lut[list(prop.geom_ids)] = i
        labels = lut[np.where(obj_types == int(mujoco.mjtObj.mjOBJ_GEOM), geom_ids, -1)]
        return labels

    def contacts(self) -> list[Contact]:
        """Active contacts now (ground truth).

        mj_step leaves no contact list behind, so they are recomputed on a
        scratch copy of the state: querying never perturbs the trajectory.
        """
        m, d = self.model, self._scratch
        mujoco.mj_copyData(d, m, self.data)
        mujoco.mj_forward(m, d)
        out = []
        force = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            mujoco.mj_contactForce(m, d, i, force)
            out.append(
                Contact(m.geom(c.geom1).name, m.geom(c.geom2).name, c.pos.copy(), float(force[0]))
            )
        return out

    def fingers_touch(self, prop: str) -> bool:
        """Whether a finger touched ``prop`` in the last physics step (ground truth)."""
        d = self.data
        if d.ncon == 0:
            return False
        pairs = d.contact.geom[: d.ncon]
        on_finger = np.isin(pairs, self._finger_geoms)
        on_prop = pairs == self.props[prop].geom_ids[1]  # (visual, collision)
        return bool(np.any((on_finger[:, 0] & on_prop[:, 1]) | (on_finger[:, 1] & on_prop[:, 0])))

    def robot_person_contacts(self) -> list[tuple[str, str]]:
        """(robot geom, person geom) names of the contacts of the last physics step
        (ground truth); empty without a person."""
        if self.person is None or self.data.ncon == 0:
            return []
        m = self.model
        pairs = self.data.contact.geom[: self.data.ncon]
        person = np.isin(pairs, list(self.person.geom_ids))
        robot = np.isin(pairs, self._robot_geoms)
        hits = (person[:, 0] & robot[:, 1]) | (person[:, 1] & robot[:, 0])
        return [
            tuple(sorted((m.geom(a).name, m.geom(b).name), key=lambda n: n.startswith("person")))
            for a, b in pairs[hits]
        ]
