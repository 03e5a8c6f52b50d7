"""The arm's Cartesian velocity interface: a 6-D twist of the hand camera or the tool
centre point -> limited arm joint velocities, servoed by the velocity actuators."""

from __future__ import annotations

import mujoco
import numpy as np

from envs.cameras import camera_pose_world
from servo.geometry.se3 import se3_log, transform

ARM_MAX_VELOCITY = np.deg2rad([36.0, 36.0, 36.0, 48.0, 48.0, 48.0])  # [rad/s]


class ArmVelocityController:
    """Cartesian velocity interface: a 6-D twist -> arm joint velocities.

    Damped least squares on the Jacobian of the commanded frame (hand camera or
    tool centre point) with respect to the arm joints, then (1) uniform scaling
    so that no joint exceeds its velocity limit (the direction of motion is
    kept) and (2) clamping so that no limited joint passes its position limit
    within the next control period. The controller integrates a joint reference
    from the commanded velocities and servos the velocity actuators to it, so
    the arm holds its pose under gravity and load when commanded zero.

    Args:
        model, data: the compiled scene.
        joint_names: arm joints, base to wrist.
        actuator_names: their velocity actuators, in the same order.
        damping: largest DLS damping lambda_max, applied at a singularity.
        singular_threshold: smallest singular value of J below which damping starts.
        hold_gain: proportional gain of the reference servo [1/s].
        limit_margin: stay this far inside each position limit [rad].
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        joint_names,
        actuator_names,
        damping: float = 0.05,
        singular_threshold: float = 0.03,
        hold_gain: float = 20.0,
        limit_margin: float = 0.02,
    ) -> None:
        self.model, self.data = model, data
        jids = [model.joint(n).id for n in joint_names]
        self.qpos_adr = np.array([model.jnt_qposadr[j] for j in jids])
        self.dof_adr = np.array([model.jnt_dofadr[j] for j in jids])
        self.act_ids = np.array([model.actuator(n).id for n in actuator_names])
        limited = np.array([bool(model.jnt_limited[j]) for j in jids])
        rng = np.array([model.jnt_range[j] for j in jids])
        self.q_min = np.where(limited, rng[:, 0] + limit_margin, -np.inf)
        self.q_max = np.where(limited, rng[:, 1] - limit_margin, np.inf)
        self.qd_max = ARM_MAX_VELOCITY.copy()
        self.damping = damping
        self.singular_threshold = singular_threshold
        self.hold_gain = hold_gain
        self.q_ref = self.q.copy()
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._kin = mujoco.MjData(model)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qpos_adr].copy()

    def reset(self) -> None:
        self.q_ref = self.q.copy()

    def frame_jacobian(
        self, point_world: np.ndarray, body_id: int, data: mujoco.MjData | None = None
    ) -> np.ndarray:
        """(6, n_arm) world-frame Jacobian [v; w] of a point fixed to ``body_id``."""
        mujoco.mj_jac(self.model, data or self.data, self._jacp, self._jacr, point_world, body_id)
        return np.vstack([self._jacp[:, self.dof_adr], self._jacr[:, self.dof_adr]])

    def _reference_kinematics(self) -> mujoco.MjData:
        """Scratch data holding the robot at its joint reference (kinematics only)."""
        kin = self._kin
        kin.qpos[:] = self.data.qpos
        kin.qpos[self.qpos_adr] = self.q_ref
        mujoco.mj_kinematics(self.model, kin)
        mujoco.mj_comPos(self.model, kin)
        mujoco.mj_camlight(self.model, kin)
        return kin

    def joint_velocities(self, twist: np.ndarray, frame: tuple[str, int], dt: float) -> np.ndarray:
        """Limited joint velocities (n_arm,) [rad/s] realising ``twist`` (6,).

        ``frame`` is ("camera", camera id) or ("site", site id); twist = (v, w)
        of that frame relative to the base, expressed in it. Kinematics are
        evaluated at the joint reference, so integrating a constant twist
        follows its screw motion however the servos lag.
        """
        kin = self._reference_kinematics()
        kind, idx = frame
        if kind == "camera":
            R = camera_pose_world(kin, idx)[:3, :3]
            point, body = kin.cam_xpos[idx], self.model.cam_bodyid[idx]
        else:
            R = kin.site_xmat[idx].reshape(3, 3)
            point, body = kin.site_xpos[idx], self.model.site_bodyid[idx]
        twist_world = np.concatenate([R @ twist[:3], R @ twist[3:]])
        J = self.frame_jacobian(point, body, kin)
        # Damped least squares with damping only near singularities
        # (Maciejewski & Klein): lambda^2 = lambda_max^2 (1 - (s_min/eps)^2).
        U, sv, Vt = np.linalg.svd(J)
        s_min = sv[-1]
        lam2 = (
            self.damping**2 * (1.0 - (s_min / self.singular_threshold) ** 2)
            if s_min < self.singular_threshold
            else 0.0
        )
        qd = Vt.T @ ((sv / (sv**2 + lam2)) * (U.T @ twist_world))
        ratio = np.max(np.abs(qd) / self.qd_max)
        if ratio > 1.0:
            qd = qd / ratio
        q = self.q_ref
        return np.clip(qd, (self.q_min - q) / dt, (self.q_max - q) / dt)

    def apply(self, qd: np.ndarray, dt: float) -> None:
        """Integrate the reference by qd (n_arm,) over dt [s] and set the actuators."""
        self.q_ref = np.clip(self.q_ref + qd * dt, self.q_min, self.q_max)
        ctrl = qd + self.hold_gain * (self.q_ref - self.q)
        self.data.ctrl[self.act_ids] = np.clip(ctrl, -self.qd_max, self.qd_max)


def solve_posture(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    controller: ArmVelocityController,
    site_id: int,
    T_world_target: np.ndarray,
    iterations: int = 300,
) -> np.ndarray:
    """Arm angles (n_arm,) placing site ``site_id`` at T_world_target (kinematics only).

    Development helper used to find :data:`POSTURES`; leaves data modified.
    """
    for _ in range(iterations):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        T = transform(data.site_xmat[site_id].reshape(3, 3), data.site_xpos[site_id])
        err_site = se3_log(np.linalg.inv(T) @ T_world_target)
        R = T[:3, :3]
        J = controller.frame_jacobian(data.site_xpos[site_id], model.site_bodyid[site_id], data)
        err_world = np.concatenate([R @ err_site[:3], R @ err_site[3:]])
        dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err_world)
        data.qpos[controller.qpos_adr] = np.clip(
            data.qpos[controller.qpos_adr] + 0.5 * dq, controller.q_min, controller.q_max
        )
    return data.qpos[controller.qpos_adr].copy()
