"""A person in the living room [004 Fig. 16]: the capture studio's dressed humanoid.

The person is dm_control's humanoid_CMU in the studio's clothes
(envs.capture.CLOTHING_TEXTURES), driven by a real CMU motion clip (14_24,
traffic-direction gestures: standing, waving, pointing, small steps; shipped as
joint positions in models_mjcf/person/idle_14_24.npz) and, to receive an
object, reaching out the right hand: the arm's hinges blend from the clip to a
damped-least-squares solution that puts the palm at a goal.

Kinematic but physical: every humanoid body is a mocap body of the scene
(MuJoCo puts it where it is told and runs no dynamics on it) whose capsules
collide with the robot, so a robot that touches the person makes a contact
that is reported, never ignored. The posing runs humanoid_CMU's own kinematics
on a separate model (compiled once per process) and copies each body's world
pose to its mocap body. The right hand's bodies do not collide with the props:
what the hand does to an object it takes is the task's script (a bounded
spring, envs.tasks.handover), not an immovable hand pressing into a grasp.

Ground truth for evaluation and oracles only: the palm, the joints, the root.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control import mjcf

from envs.assets import model_path
from envs.capture import CLOTHING_TEXTURES, HUMANOID_XML, clothing_of
from servo.errors import ConfigError
from servo.human.common.body import JOINT_BODIES

PREFIX = "person_"
IDLE_CLIP = "person/idle_14_24.npz"
# The right hand and forearm: no contacts with the props (the take is scripted).
HAND_BODIES = ("rradius", "rwrist", "rhand", "rfingers", "rthumb")
# The arm hinges the reach moves, shoulder to elbow (humanoid_CMU joint names).
REACH_JOINTS = ("rclaviclerz", "rclaviclery", "rhumerusrz", "rhumerusry", "rhumerusrx", "rradiusrx")
ARM_LENGTH_M = 0.574  # humanoid_CMU's shoulder to the palm's centre, arm straight [m]
PALM_GEOM = "rhand"  # the palm: the centre of the right hand's geom
# The joints a HumanPose of the living room's person reports: the studio's, and the palm.
PERSON_JOINTS = (*JOINT_BODIES, "rpalm")
_GEOM_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
}
FORWARD_LOCAL = np.array([0.0, -1.0, 0.0])  # humanoid_CMU faces -y of its root frame
# The room's calibrated cameras: one high in each corner, all looking at the open floor
# between the table, the shelf and the sofa where the person stands [m, world].
ROOM_CAMERAS = {
    "room0": (-2.3, 2.8, 2.4),
    "room1": (4.3, 2.8, 2.4),
    "room2": (4.3, -2.8, 2.4),
    "room3": (-2.3, -2.8, 2.4),
}
ROOM_CAMERA_TARGET = (0.9, 0.0, 0.9)
ROOM_CAMERA_FOVY_DEG = 55.0


@functools.cache
def humanoid_model() -> mujoco.MjModel:
    """humanoid_CMU compiled once (its kinematics and geometry; never stepped)."""
    from dm_control import mujoco as dm_mujoco
    from dm_control.suite import common

    physics = dm_mujoco.Physics.from_xml_string(common.read_model(HUMANOID_XML), common.ASSETS)
    return physics.model.ptr


@functools.cache
def idle_clip() -> tuple[np.ndarray, float]:
    """The shipped idle motion: qpos (T, 63) of humanoid_CMU and its fps."""
    data = np.load(model_path(IDLE_CLIP))
    qpos, fps = data["qpos"].astype(float), float(data["fps"])
    nq = humanoid_model().nq
    if qpos.ndim != 2 or qpos.shape[1] != nq or not np.all(np.isfinite(qpos)):
        raise ConfigError(f"{IDLE_CLIP}: expected finite (T, {nq}) joint positions")
    return qpos, fps


def _yaw_of(quat: np.ndarray) -> float:
    """Heading [rad] of a humanoid root orientation (w, x, y, z): where its front points."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
    f = R.reshape(3, 3) @ FORWARD_LOCAL
    return math.atan2(f[1], f[0])


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def attach_person(arena: mjcf.RootElement, prop_bodies: tuple[str, ...] = ()) -> None:
    """Add the person to a scene's MJCF: clothing materials and one mocap body per
    humanoid_CMU body (named PREFIX + body), its geoms as compiled; the right hand's
    bodies excluded from contacts with ``prop_bodies`` (MJCF body names)."""
    m = humanoid_model()
    for name, spec in CLOTHING_TEXTURES.items():
        arena.asset.add("texture", name=PREFIX + name, type="cube", width=64, height=64, **spec)
        arena.asset.add("material", name=PREFIX + name, texture=PREFIX + name,
                        texrepeat=(2, 2), specular=0.1, shininess=0.1)  # fmt: skip
    for b in range(1, m.nbody):
        name = m.body(b).name
        body = arena.worldbody.add("body", name=PREFIX + name, mocap=True, pos=(0, 0, -5))
        cloth = PREFIX + clothing_of(name)
        for g in np.flatnonzero(m.geom_bodyid == b):
            if m.geom(g).name in ("leye", "reye"):
                continue
            kind = _GEOM_TYPES.get(int(m.geom_type[g]))
            if kind is None:
                raise ConfigError(f"person: geom type {m.geom_type[g]} of '{name}' unsupported")
            size = m.geom_size[g][: {"sphere": 1, "capsule": 2}.get(kind, 3)]
            body.add("geom", name=PREFIX + m.geom(g).name, type=kind, size=size,
                     pos=m.geom_pos[g], quat=m.geom_quat[g], material=cloth,
                     contype=1, conaffinity=1, group=1)  # fmt: skip
        if name in HAND_BODIES:
            for prop in prop_bodies:
                arena.contact.add("exclude", body1=PREFIX + name, body2=prop)


def nearest_room_camera(xy) -> str:
    """The room camera nearest a place on the floor (2,) [m]."""
    p = np.asarray(xy, dtype=float)[:2]
    return min(ROOM_CAMERAS, key=lambda n: float(np.linalg.norm(np.array(ROOM_CAMERAS[n][:2]) - p)))


def add_room_cameras(arena: mjcf.RootElement) -> tuple[str, ...]:
    """Add the ROOM_CAMERAS to a scene's MJCF; their names."""
    from envs.cameras import mujoco_from_opencv_rotation
    from servo.geometry.se3 import look_at

    target = np.array(ROOM_CAMERA_TARGET)
    for name, eye in ROOM_CAMERAS.items():
        R = mujoco_from_opencv_rotation(look_at(np.array(eye), target)[:3, :3])
        arena.worldbody.add("camera", name=name, pos=eye, fovy=ROOM_CAMERA_FOVY_DEG,
                            xyaxes=np.concatenate([R[:, 0], R[:, 1]]))  # fmt: skip
    return tuple(ROOM_CAMERAS)


@dataclass(frozen=True)
class PersonPlacement:
    """Where the person stands and how they move (drawn per episode).

    Attributes:
        x, y: the root's place on the floor, world frame [m].
        yaw: the heading the person faces [rad] (world, about z).
        clip_start_s: where in the idle clip the episode starts [s].
        sway_m: amplitude of the body's sway while reaching [m].
        sway_period_s: its period [s]; sway_phase: its phase [rad].
    """

    x: float
    y: float
    yaw: float
    clip_start_s: float = 0.0
    sway_m: float = 0.03
    sway_period_s: float = 3.0
    sway_phase: float = 0.0

    def __post_init__(self) -> None:
        values = (self.x, self.y, self.yaw, self.clip_start_s, self.sway_m, self.sway_period_s)
        if not all(math.isfinite(v) for v in values):
            raise ConfigError(f"PersonPlacement must be finite, got {self}")
        if not (0 <= self.sway_m <= 0.1 and self.sway_period_s > 0.5 and self.clip_start_s >= 0):
            raise ConfigError(
                "PersonPlacement: sway_m in [0, 0.1] m, sway_period_s > 0.5 s and "
                f"clip_start_s >= 0 required, got {self}"
            )


class RoomPerson:
    """The person of a compiled scene: pose them, read their ground truth.

    ``update(t)`` poses the person at time ``t`` [s]: the idle clip (played back and
    forth), or, while a reach is under way (``reach``), standing still at the pose the
    reach began from, swaying, with the right arm blended towards the palm goal.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.model, self.data = model, data
        self._km = humanoid_model()
        self._kd = mujoco.MjData(self._km)
        km = self._km
        self._mocap = np.array(
            [
                model.body_mocapid[model.body(PREFIX + km.body(b).name).id]
                for b in range(1, km.nbody)
            ]
        )
        if np.any(self._mocap < 0):
            raise ConfigError("RoomPerson: the scene's person bodies are not mocap bodies")
        self.geom_ids = frozenset(
            g
            for g in range(model.ngeom)
            if model.body(model.geom_bodyid[g]).name.startswith(PREFIX)
        )
        self._palm_geom = km.geom(PALM_GEOM).id
        self._hand_body = km.body("rhand").id
        self._shoulder_body = km.body("rhumerus").id
        self._joint_bodies = np.array([km.body(n).id for n in JOINT_BODIES])
        joints = [km.joint(n) for n in REACH_JOINTS]
        self._reach_qadr = np.array([j.qposadr[0] for j in joints])
        self._reach_dof = np.array([j.dofadr[0] for j in joints])
        self._reach_range = np.array([km.jnt_range[j.id] for j in joints])
        self._clip, self._fps = idle_clip()
        self._clip_xy = (self._clip[:, :2].min(axis=0) + self._clip[:, :2].max(axis=0)) / 2
        self._clip_yaw = math.atan2(
            *np.mean([[math.sin(a), math.cos(a)] for a in map(_yaw_of, self._clip[:, 3:7])], 0)
        )
        self.placement: PersonPlacement | None = None
        self.reach_goal: np.ndarray | None = None  # world [m], where the palm is sent
        self.reach_blend = 0.0  # 0: the clip's arm, 1: the reach's
        self._frozen: np.ndarray | None = None  # the pose a reach starts from
        self._q_reach: np.ndarray | None = None
        self.qpos = np.zeros(km.nq)

    # ----------------------------------------------------------------- posing
    def reset(self, placement: PersonPlacement) -> None:
        self.placement = placement
        self.reach_goal, self.reach_blend = None, 0.0
        self._frozen = self._q_reach = None
        self.update(0.0)

    def clip_pose(self, t: float) -> np.ndarray:
        """(nq,) the idle clip's pose at ``t`` [s], moved to the placement (ping-pong)."""
        p = self.placement
        n = len(self._clip)
        f = (p.clip_start_s + t) * self._fps
        period = 2 * (n - 1)
        f = f % period
        f = period - f if f > n - 1 else f
        k = min(int(f), n - 2)
        s = f - k
        q = (1 - s) * self._clip[k] + s * self._clip[k + 1]
        q[3:7] /= np.linalg.norm(q[3:7])
        turn = p.yaw - self._clip_yaw
        c, si = math.cos(turn), math.sin(turn)
        dx, dy = q[:2] - self._clip_xy
        q[:2] = (p.x + c * dx - si * dy, p.y + si * dx + c * dy)
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, _yaw_quat(turn), q[3:7])
        q[3:7] = out
        return q

    def start_reach(self, t: float, goal_world: np.ndarray) -> None:
        """Stand still at the pose of time ``t`` and send the palm towards ``goal_world``
        (3,) [m], or the nearest point to it the arm reaches within its joint limits
        (``reach_goal`` then says where)."""
        self._frozen = self.clip_pose(t)
        self._q_reach = self._solve_first(self._frozen, np.asarray(goal_world, dtype=float))
        # as near the goal as the arm's joint limits allow: the palm goes there
        self.reach_goal = self._palm_at(self._frozen, self._q_reach)

    def update(self, t: float) -> None:
        """Pose the person at time ``t`` [s] (mocap bodies; the scene's kinematics follow
        at the next physics step)."""
        if self._frozen is None:
            q = self.clip_pose(t)
        else:
            q = self._frozen.copy()
            p = self.placement
            side = np.array([-math.sin(p.yaw), math.cos(p.yaw)])
            front = np.array([math.cos(p.yaw), math.sin(p.yaw)])
            w = 2 * math.pi * t / p.sway_period_s + p.sway_phase
            sway = p.sway_m * (math.sin(w) * side + 0.5 * math.sin(2 * w) * front)
            q[:2] += sway
            if self.reach_goal is not None:  # the palm sways with the body
                goal = self.reach_goal + np.array([*sway, 0.0])
                self._q_reach = self._solve_reach(q, goal, self._q_reach)
            s = self.reach_blend * self.reach_blend * (3 - 2 * self.reach_blend)
            q[self._reach_qadr] = (1 - s) * self._frozen[self._reach_qadr] + s * self._q_reach
        self._pose(q)

    def _pose(self, q: np.ndarray) -> None:
        self.qpos = q
        self._kd.qpos[:] = q
        mujoco.mj_kinematics(self._km, self._kd)
        self.data.mocap_pos[self._mocap] = self._kd.xpos[1:]
        self.data.mocap_quat[self._mocap] = self._kd.xquat[1:]

    def _solve_first(self, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
        """The reach's first solution: the best of a few starts (the arm as it is, the
        T-pose's, the middle of the joints' ranges), each solved to convergence."""
        starts = (q[self._reach_qadr], np.zeros(len(self._reach_qadr)), self._reach_range.mean(1))
        best, best_e = None, math.inf
        for start in starts:
            x = self._solve_reach(q, goal, start.copy(), iterations=300)
            e = float(np.linalg.norm(self._palm_at(q, x) - goal))
            if e < best_e - 1e-4:
                best, best_e = x, e
        return best

    def _palm_at(self, q: np.ndarray, q_arm: np.ndarray) -> np.ndarray:
        qq = q.copy()
        qq[self._reach_qadr] = q_arm
        self._kd.qpos[:] = qq
        mujoco.mj_kinematics(self._km, self._kd)
        return self._kd.geom_xpos[self._palm_geom].copy()

    def _solve_reach(
        self, q: np.ndarray, goal: np.ndarray, q_arm: np.ndarray, iterations: int = 30
    ) -> np.ndarray:
        """The reach joints' angles (6,) [rad] that put the palm nearest ``goal`` with the
        rest of the body at ``q``: bounded least squares (L-BFGS-B within the joints'
        limits, the gradient from MuJoCo's Jacobian), from ``q_arm``, with a small pull
        towards it (the nearest of several solutions)."""
        from scipy.optimize import minimize

        km, kd = self._km, self._kd
        jacp = np.zeros((3, km.nv))
        qq = q.copy()
        q_start = q_arm.copy()

        def cost(x: np.ndarray) -> tuple[float, np.ndarray]:
            qq[self._reach_qadr] = x
            kd.qpos[:] = qq
            mujoco.mj_kinematics(km, kd)
            mujoco.mj_comPos(km, kd)  # mj_jac reads cdof and subtree_com
            palm = kd.geom_xpos[self._palm_geom]
            e = palm - goal
            mujoco.mj_jac(km, kd, jacp, None, palm, self._hand_body)
            J = jacp[:, self._reach_dof]
            r = x - q_start
            return float(e @ e + 1e-4 * r @ r), 2 * J.T @ e + 2e-4 * r

        result = minimize(
            cost,
            np.clip(q_arm, self._reach_range[:, 0], self._reach_range[:, 1]),
            jac=True,
            method="L-BFGS-B",
            bounds=self._reach_range,
            options={"maxiter": iterations},
        )
        return result.x

    # ----------------------------------------------------------- ground truth
    def palm(self) -> np.ndarray:
        """(3,) world position [m] of the right palm, as posed."""
        return self._kd.geom_xpos[self._palm_geom].copy()

    def T_world_hand(self) -> np.ndarray:
        """(4, 4) world pose of the right hand's body, as posed."""
        T = np.eye(4)
        T[:3, :3] = self._kd.xmat[self._hand_body].reshape(3, 3)
        T[:3, 3] = self._kd.xpos[self._hand_body]
        return T

    def joint_positions(self) -> np.ndarray:
        """(len(PERSON_JOINTS), 3) world positions [m]: JOINT_BODIES' origins and the palm."""
        return np.vstack([self._kd.xpos[self._joint_bodies], self.palm()])

    def shoulder(self) -> np.ndarray:
        """(3,) world position [m] of the right shoulder (the humerus' origin), as posed."""
        return self._kd.xpos[self._shoulder_body].copy()

    def root_xy(self) -> np.ndarray:
        """(2,) the root's (pelvis') place on the floor [m]."""
        return self.qpos[:2].copy()

    def hinge_angles(self) -> np.ndarray:
        """(56,) humanoid_CMU hinge angles [rad] as posed."""
        return self.qpos[7:].copy()
