"""Predefined grasps per object and the choice of a feasible one [004 §6.1].

The gripper frame (``ee``): z = approach, x = closing direction, origin at the
tool centre point between the pads. A grasp is the pose T_obj_ee of that frame
at grasp time in the object frame, and a pre-grasp pose ``pregrasp_distance``
back along the approach axis. Grasps here are top grasps of upright objects:
the fingers close across a horizontal dimension that fits the hand, gripping
the top ``grip_depth`` of the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from servo.geometry.se3 import so3_log, transform
from servo.objects import ObjectModel

MAX_OPENING_M = 0.11  # widest object the hand closes on with margin [m]
GRIP_DEPTH_M = 0.035  # tool centre point below the object's top [m]


@dataclass(frozen=True)
class Grasp:
    """A grasp in the object frame.

    Attributes:
        name: e.g. ``top_y_0`` (top grasp, closing along object y, first variant).
        T_obj_ee: (4, 4) gripper pose at grasp time.
        width: object width between the fingers [m].
        pregrasp_distance: retreat along -approach for the pre-grasp [m].
    """

    name: str
    T_obj_ee: np.ndarray
    width: float
    pregrasp_distance: float = 0.10

    @property
    def T_obj_pregrasp(self) -> np.ndarray:
        T = self.T_obj_ee.copy()
        T[:3, 3] -= self.pregrasp_distance * T[:3, 2]
        return T


def _top_grasp(name: str, closing_obj: np.ndarray, z_tcp: float, width: float) -> Grasp:
    z_g = np.array([0.0, 0.0, -1.0])
    x_g = closing_obj / np.linalg.norm(closing_obj)
    y_g = np.cross(z_g, x_g)
    return Grasp(name, transform(np.column_stack([x_g, y_g, z_g]), [0.0, 0.0, z_tcp]), width)


def predefined_grasps(model: ObjectModel) -> list[Grasp]:
    """The grasp set of an object: top grasps across every dimension that fits the hand."""
    z_tcp = model.height / 2 - min(GRIP_DEPTH_M, model.height / 2 - 0.01)
    grasps: list[Grasp] = []
    if model.shape == "box":
        for axis, width in (("x", model.size[0]), ("y", model.size[1])):
            if width > MAX_OPENING_M:
                continue
            closing = np.array([1.0, 0.0, 0.0]) if axis == "x" else np.array([0.0, 1.0, 0.0])
            for k, sign in enumerate((1.0, -1.0)):
                grasps.append(_top_grasp(f"top_{axis}_{k}", sign * closing, z_tcp, width))
    else:
        width = 2 * model.size[0]
        if width <= MAX_OPENING_M:
            for k in range(12):  # the can is symmetric about z: every 30 deg
                a = k * np.pi / 6
                grasps.append(
                    _top_grasp(f"top_{k * 30}", np.array([np.cos(a), np.sin(a), 0.0]), z_tcp, width)
                )
    return grasps


def choose_grasp(
    grasps: list[Grasp], T_base_obj: np.ndarray, T_base_ee: np.ndarray
) -> Grasp | None:
    """The feasible grasp needing the least rotation of the gripper from where it is.

    Feasible: the approach points downwards in the base frame (the object stands
    upright), and the grasp's camera side (-y of the gripper) faces the robot
    rather than away from it, so the hand camera keeps the object in view.
    None when no grasp is feasible (e.g. the object lies on its side).
    """
    best, best_angle = None, np.inf
    for g in grasps:
        T = T_base_obj @ g.T_obj_pregrasp
        if T[2, 2] > -0.7:
            continue
        towards_robot = -T_base_obj[:2, 3] / max(np.linalg.norm(T_base_obj[:2, 3]), 1e-9)
        if (-T[:2, 1]) @ towards_robot < -0.2:
            continue
        angle = np.linalg.norm(so3_log(T_base_ee[:3, :3].T @ T[:3, :3]))
        if angle < best_angle:
            best, best_angle = g, angle
    return best
