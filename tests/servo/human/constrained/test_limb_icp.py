"""The upper body of [002] and per-limb ICP [002 §4.1]."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.geometry.se3 import so3_exp
from servo.human.common.body import closest_on_capsules
from servo.human.constrained.limb_icp import (
    LANDMARKS,
    UNSEEN_VARIANCE,
    UpperBody,
    apply_motions,
    close_joints,
    icp_motions,
)


@pytest.fixture(scope="module")
def upper(humanoid):
    model, q = humanoid
    return (model, q, *UpperBody.of_body(model, q))


def test_the_model_joins_its_limbs_and_reports_the_bodies(upper):
    model, q, body, R, p = upper
    assert body.limb_names == ("torso", "head", "lupperarm", "lforearm", "rupperarm", "rforearm")
    J = body.joints_world(R, p)
    assert np.allclose(J[:, 0], J[:, 1])  # each joint where both its limbs put it
    pos, _ = model.forward(q)
    assert np.allclose(body.landmarks(R, p), [pos[model.body(b)] for b in LANDMARKS])


def test_closest_points_lie_on_the_surface_at_the_distance():
    ends = np.array([[[0.0, 0, 0], [1.0, 0, 0]]])
    c, d, x, n = closest_on_capsules(
        np.array([[0.5, 0.3, 0.0], [1.2, 0, 0]]), ends, np.array([0.1])
    )
    assert np.allclose(d, [0.2, 0.1]) and np.allclose(x, [[0.5, 0.1, 0], [1.1, 0, 0]])
    assert np.allclose(n, [[0, 1, 0], [1, 0, 0]])


def test_one_icp_step_recovers_small_limb_motions(upper, capsule_surface_points):
    _, _, body, R, p = upper
    rng = np.random.default_rng(3)
    true = np.zeros(36)
    for i in range(6):
        true[6 * i : 6 * i + 3] = rng.normal(scale=0.01, size=3)  # ~0.6 deg
        true[6 * i + 3 : 6 * i + 6] = rng.normal(scale=0.004, size=3)  # ~4 mm
    R1, p1 = apply_motions(R, p, true)
    Y = capsule_surface_points(body.capsules_world(R1, p1), body.capsule_radius, 400, rng)
    Rk, pk = R, p
    for _ in range(4):  # ICP: re-match, re-fit
        Delta, Sigma, counts = icp_motions(body, Rk, pk, Y)
        Rk, pk = apply_motions(Rk, pk, Delta)
    err = body.landmarks(Rk, pk) - body.landmarks(R1, p1)
    assert np.max(np.linalg.norm(err, axis=1)) < 0.001  # motions of ~4-30 mm
    assert np.all(counts > 100)
    assert np.all(np.linalg.eigvalsh(Sigma) > 0)  # a covariance
    assert np.max(np.diag(Sigma)) < 1e-3  # well measured


def test_a_limb_without_points_is_left_to_the_joints(upper, capsule_surface_points):
    _, _, body, R, p = upper
    rng = np.random.default_rng(0)
    ends = body.capsules_world(R, p)
    torso = body.capsule_limb == 0
    Y = capsule_surface_points(ends[torso], body.capsule_radius[torso], 300, rng)
    Delta, Sigma, counts = icp_motions(body, R, p, Y)
    assert counts[0] > 100 and np.all(counts[2:] < 15)  # a few shoulder points at most
    assert np.allclose(Delta[12:], 0) and np.allclose(np.diag(Sigma)[12:], UNSEEN_VARIANCE)
    with pytest.raises(ConfigError, match=r"\(M, 3\)"):
        icp_motions(body, R, p, np.zeros((5, 2)))


def test_closing_the_joints_removes_the_second_order_gap(upper):
    _, _, body, R, p = upper
    big = np.zeros(36)
    big[6 * 3 : 6 * 3 + 3] = [0.0, 0.6, 0.0]  # the left forearm turned 34 deg about the origin
    R1, p1 = apply_motions(R, p, big)
    assert np.linalg.norm(np.diff(body.joints_world(R1, p1), axis=1)) > 0.1
    p2 = close_joints(body, R1, p1)
    assert np.allclose(np.diff(body.joints_world(R1, p2), axis=1), 0, atol=1e-12)
    assert np.allclose(R1[3], so3_exp(big[18:21]) @ R[3])
