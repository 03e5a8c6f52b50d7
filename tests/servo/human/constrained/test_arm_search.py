"""The arm search: rotations between directions, and a stick found among points."""

from __future__ import annotations

import numpy as np

from servo.human.constrained import arm_search


def test_rotations_between_take_the_direction_onto_each_target():
    rng = np.random.default_rng(0)
    a = np.array([0.0, 0.3, -1.0])
    D = rng.normal(size=(50, 3))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    D[0] = a / np.linalg.norm(a)  # no turn
    D[1] = -D[0]  # half a turn
    R = arm_search.rotations_between(a, D)
    assert np.allclose(np.einsum("cij,j->ci", R, a / np.linalg.norm(a)), D, atol=1e-9)
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)


def _stick_points(a, b, radius, n, rng):
    t = rng.uniform(0, 1, n)
    axis = (b - a) / np.linalg.norm(b - a)
    u = np.cross(axis, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    phi = rng.uniform(0, 2 * np.pi, n)
    return a + t[:, None] * (b - a) + radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)


def test_an_arm_pointing_elsewhere_is_turned_onto_its_points():
    rng = np.random.default_rng(1)
    S = np.zeros(3)
    true_d = np.array([0.6, -0.2, -0.77])
    true_d /= np.linalg.norm(true_d)
    E_true, W_true = S + 0.28 * true_d, S + 0.55 * true_d
    P = np.vstack(
        [_stick_points(S, E_true, 0.04, 60, rng), _stick_points(E_true, W_true, 0.035, 60, rng)]
    )
    E, W = S + [0.0, 0.0, 0.28], S + [0.0, 0.0, 0.55]  # the tracked arm points up
    fixed = np.array([[[1.0, 1.0, 1.0], [1.0, 1.0, 1.3]]] * 2)  # the other arm, far away
    radius = np.array([0.04, 0.035, 0.04, 0.035])

    def turns(D):
        E1, W1 = S + 0.28 * D, S + 0.55 * D
        S_ = np.broadcast_to(S, D.shape)
        return np.stack([np.stack([np.stack([S_, E1], 1), np.stack([E1, W1], 1)], 1)])

    now = arm_search.stick_sums(np.concatenate([[[S, E], [E, W]], fixed])[None], radius, P, 0.15)[0]
    d, variant = arm_search.best_direction(turns, fixed, radius, P, 0.15, float(now), 0.5)
    assert np.degrees(np.arccos(np.clip(d @ true_d, -1, 1))) < 8.0 and variant == 0
    # an arm already where its points are is left alone
    right = np.concatenate([[[S, E_true], [E_true, W_true]], fixed])[None]
    best = arm_search.stick_sums(right, radius, P, 0.15)[0]
    assert arm_search.best_direction(turns, fixed, radius, P, 0.15, float(best), 0.5) is None
