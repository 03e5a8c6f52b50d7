"""What the human experiments build from the studio: the lead-in between two poses."""

from __future__ import annotations

import math

import numpy as np

from envs.human_library import transition


def test_the_transition_starts_at_the_reference_pose_and_ends_next_to_the_clip():
    q_from, q_to = np.zeros(10), np.zeros(10)
    q_from[3], q_to[3:7] = 1.0, (math.cos(0.5), 0.0, 0.0, math.sin(0.5))  # a 1 rad turn
    q_to[:3], q_to[7:] = (1.0, -2.0, 0.1), (0.3, -0.6, 1.2)
    qs = transition(q_from, q_to, 10)
    assert np.array_equal(qs[0], q_from) and len(qs) == 10
    assert np.allclose(np.linalg.norm(qs[:, 3:7], axis=1), 1.0)
    steps = np.linalg.norm(np.diff(np.vstack([qs, q_to]), axis=0), axis=1)
    assert steps.max() < 2.5 * steps.mean()  # smooth: no jump at either end
    assert steps[0] < steps[4] and steps[-1] < steps[4]  # it eases in and out
