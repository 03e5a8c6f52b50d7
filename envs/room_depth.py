"""The living room's cameras as RGB-D sensors: depth with a sensor's noise, and the
empty room's depth for a background model.

A vision human tracker in the room takes depth ([002]'s stereo input); the room's
corner cameras (envs.person.ROOM_CAMERAS) carry a depth image beside the colour one
when the episode asks for it (``Simulation.depth_cameras``). The depth is the
renderer's, along the optical axis, with the random error of a structured-light
RGB-D camera: Gaussian, of standard deviation ``DEPTH_NOISE_PER_M2 · z²`` (about
1.5 cm at 3 m, 5 cm at 6 m); beyond the sensor's range or where nothing is seen it is
inf (no measurement).

The empty room's depth is what a robot maps before anyone walks in: the same view
with the person and the robot taken out of it (rendered on a scratch copy of the
state; the simulation is not touched).
"""

from __future__ import annotations

import mujoco
import numpy as np

from envs.person import PREFIX

DEPTH_NOISE_PER_M2 = 1.5e-3  # σ_z = k z² [1/m]: the sensor's random depth error
DEPTH_RANGE_M = 8.0  # farther than this: no measurement [m]
AWAY_M = 1000.0  # where the person and the robot go for the empty room's picture [m]


class RoomDepth:
    """Depth images of a Simulation's room cameras (see the module docstring).

    Args:
        sim: the envs.sim.Simulation (its renderers, cameras and robot).
        seed: seeds the depth noise.
    """

    def __init__(self, sim, seed: int = 0) -> None:
        self.sim = sim
        self.rng = np.random.default_rng([seed, 0xDE97])
        m = sim.model
        self._person_mocap = np.array(
            [m.body_mocapid[b] for b in range(m.nbody) if m.body(b).name.startswith(PREFIX)]
        )
        self._empty = mujoco.MjData(m)

    def depth(self, name: str, noise: bool = True, data: mujoco.MjData | None = None):
        """(H, W) depth [m] of camera ``name`` at the simulation's image size (inf: none)."""
        sim = self.sim
        sim._check_camera(name)
        w, h = sim._image_size(name, None, None)
        z = sim._renderers.render(data or sim.data, sim.camera_ids[name], w, h, depth=True)
        z = np.where(z < DEPTH_RANGE_M, z.astype(float), np.inf)
        if noise:
            finite = np.isfinite(z)
            z[finite] += self.rng.normal(0.0, 1.0, int(finite.sum())) * (
                DEPTH_NOISE_PER_M2 * z[finite] ** 2
            )
        return z

    def empty_room(self, name: str, n_frames: int = 5) -> np.ndarray:
        """(n_frames, H, W) depths [m] of the room without the person and the robot, from
        camera ``name`` (for servo.human.common.depth.DepthBackground)."""
        sim, d = self.sim, self._empty
        m = sim.model
        d.qpos[:] = sim.data.qpos
        d.mocap_pos[:], d.mocap_quat[:] = sim.data.mocap_pos, sim.data.mocap_quat
        if len(self._person_mocap):
            d.mocap_pos[self._person_mocap, 2] -= AWAY_M
        d.qpos[sim.robot.base_qadr[:2]] += AWAY_M  # the base's planar x, y
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        return np.stack([self.depth(name, data=d) for _ in range(n_frames)])
