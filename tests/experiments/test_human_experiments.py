"""Helpers of the human-capture experiment scripts."""

from __future__ import annotations

import math

import numpy as np


def test_the_turntable_turns_the_whole_body_about_the_vertical(experiment):
    from servo.human.body import quat_to_matrix

    tsfs = experiment("temporal_sfs")
    q0 = np.zeros(63)
    q0[:3] = (0.3, 0.1, 1.0)
    q0[3:7] = (math.cos(0.3), math.sin(0.3), 0.0, 0.0)  # some tilt of the root
    q = tsfs._turned(q0, math.radians(30))
    Rz = quat_to_matrix([math.cos(math.radians(15)), 0, 0, math.sin(math.radians(15))])
    assert np.allclose(quat_to_matrix(q[3:7]), Rz @ quat_to_matrix(q0[3:7]))
    assert np.allclose(q[:3], Rz @ q0[:3]) and np.array_equal(q[7:], q0[7:])


def test_iou_of_silhouettes(experiment):
    vh = experiment("visual_hull")
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[:2], b[1:3] = True, True
    assert vh._iou(a, b) == 4 / 12 and vh._iou(a, a) == 1.0
    assert vh._iou(np.zeros((2, 2), bool), np.zeros((2, 2), bool)) == 1.0
