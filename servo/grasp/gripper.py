"""The robot's own gripper as boxes, for trackers looking past it.

The parallel-jaw gripper's shape (the robot's specification, like its
hand-eye calibration), in the ``ee`` frame (tool centre point between the
pads, z = approach, x = closing): the palm with the flange, the hand camera's
housing, the two fingers (placed by the measured opening) and the last wrist
link above the flange. Every box grows by ``margin_m``: model edges right at
the gripper's outline are as unreliable as hidden ones (the gripper's own
edges are there).
"""

from __future__ import annotations

import numpy as np

from servo.geometry.boxes import OrientedBox
from servo.geometry.se3 import transform

TCP_FROM_FLANGE_M = 0.125  # the tool centre point ahead of the wrist flange [m]
FINGER_HALF_M = np.array([0.006, 0.022, 0.045])  # half extents of a finger [m]
FINGER_Z_FLANGE_M = 0.105  # finger centre ahead of the flange [m]
_RIGID = (  # (centre in the flange frame, half extents) [m]
    ((0.0, 0.0, 0.04), (0.075, 0.03, 0.02)),  # palm
    ((0.0, 0.0, 0.01), (0.035, 0.035, 0.01)),  # flange
    ((0.0, -0.07, 0.025), (0.02, 0.015, 0.02)),  # hand camera housing
    ((0.0, 0.0, -0.06), (0.04, 0.04, 0.06)),  # last wrist link
)


def gripper_boxes(opening_m: float, margin_m: float = 0.004) -> tuple[OrientedBox, ...]:
    """The gripper's boxes in the ee frame for a pad-to-pad opening [m]."""
    boxes = []
    for centre, half in _RIGID:
        c = np.array(centre) - (0.0, 0.0, TCP_FROM_FLANGE_M)
        boxes.append(OrientedBox(transform(np.eye(3), c), np.array(half) + margin_m))
    x = max(float(opening_m), 0.0) / 2 + FINGER_HALF_M[0]
    z = FINGER_Z_FLANGE_M - TCP_FROM_FLANGE_M
    for sign in (-1.0, 1.0):
        c = np.array([sign * x, 0.0, z])
        boxes.append(OrientedBox(transform(np.eye(3), c), FINGER_HALF_M + margin_m))
    return tuple(boxes)


def gripper_occluders(
    T_cam_ee: np.ndarray, opening_m: float, margin_m: float = 0.004
) -> tuple[OrientedBox, ...]:
    """The gripper's boxes in a camera's frame: T_cam_ee (4, 4) from kinematics + calibration."""
    return tuple(b.moved(T_cam_ee) for b in gripper_boxes(opening_m, margin_m))
