"""Articulated constraints by projection ([002 §5], [002 eqs. 3–9])."""

from __future__ import annotations

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.human.constrained.articulated_projection import (
    articulated_coordinates,
    joint_constraint_matrix,
    joint_rotation_prior,
    nullspace_basis,
    projection_matrix,
)

# [002]'s upper body: torso 0, head 1, upper arms 2/4, forearms 3/5
PAIRS = np.array([(0, 1), (0, 2), (2, 3), (0, 4), (4, 5)])
JOINTS = np.array([[0, 0, 1.45], [0.18, 0, 1.4], [0.45, 0, 1.4], [-0.18, 0, 1.4], [-0.45, 0, 1.4]])


@pytest.fixture
def system():
    rng = np.random.default_rng(7)
    Phi = joint_constraint_matrix(JOINTS, PAIRS, 6)
    V = nullspace_basis(Phi)
    blocks = []
    for _ in range(6):
        A = rng.normal(size=(6, 6))
        blocks.append(A @ A.T + 0.1 * np.eye(6))
    Sigma = np.zeros((36, 36))
    for i, b in enumerate(blocks):
        Sigma[6 * i : 6 * i + 6, 6 * i : 6 * i + 6] = b
    return Phi, V, Sigma, rng


def _moves(Delta, M, limb):
    w, t = Delta[6 * limb : 6 * limb + 3], Delta[6 * limb + 3 : 6 * limb + 6]
    return np.cross(w, M) + t


def test_the_nullspace_has_the_articulated_dimension(system):
    Phi, V, _, _ = system
    assert Phi.shape == (15, 36)
    assert V.shape == (36, 36 - 15)  # 6 for the torso + 3 per spherical joint
    assert np.allclose(V.T @ V, np.eye(21), atol=1e-10) and np.allclose(Phi @ V, 0, atol=1e-10)


def test_the_constraint_is_eq_3(system):
    Phi, _, _, rng = system
    Delta = rng.normal(size=36)
    r = Phi @ Delta
    for k, ((i, j), M) in enumerate(zip(PAIRS, JOINTS, strict=True)):
        # -[M]x (w_i - w_j) + t_i - t_j is the joint's motion as limb j minus as limb i
        assert np.allclose(-r[3 * k : 3 * k + 3], _moves(Delta, M, i) - _moves(Delta, M, j))


def test_p_is_a_projection_onto_articulated_motions(system):
    Phi, V, Sigma, rng = system
    P = projection_matrix(V, Sigma)
    assert np.allclose(P @ P, P, atol=1e-9)
    Delta = rng.normal(size=36)
    projected = P @ Delta
    assert np.max(np.abs(Phi @ projected)) < 1e-10  # every joint holds
    articulated = V @ rng.normal(size=21)
    assert np.allclose(P @ articulated, articulated, atol=1e-10)  # unchanged
    rigid = np.tile(rng.normal(size=6), 6)  # the whole body moved alike is articulated
    assert np.allclose(Phi @ rigid, 0, atol=1e-12)
    assert np.allclose(V @ articulated_coordinates(V, Sigma, Delta), projected)


def test_the_projection_is_the_mahalanobis_nearest(system):
    _, V, Sigma, rng = system
    Si = np.linalg.inv(Sigma)
    Delta = rng.normal(size=36)
    best = projection_matrix(V, Sigma) @ Delta

    def cost(x):
        return (x - Delta) @ Si @ (x - Delta)

    for _ in range(50):
        assert cost(best) <= cost(best + V @ rng.normal(scale=0.05, size=21)) + 1e-12


def test_a_well_measured_limb_keeps_its_motion(system):
    _, V, Sigma, rng = system
    Sigma = np.eye(36) * 1e2  # nothing known ...
    Sigma[:6, :6] = 1e-6 * np.eye(6)  # ... but the torso
    Delta = rng.normal(scale=0.01, size=36)
    projected = projection_matrix(V, Sigma) @ Delta
    assert np.allclose(projected[:6], Delta[:6], atol=1e-5)


def test_the_joint_prior_makes_a_free_spin_follow_the_parent():
    """The head (a sphere on the neck) gives no information on its turn about the vertical:
    [002 eq. 9] keeps it still in the world while the torso turns (the neck twists); with the
    joint prior it turns with the torso, and the measured motions hardly change."""
    V = nullspace_basis(joint_constraint_matrix(JOINTS, PAIRS, 6))
    info = np.tile(np.r_[1e4, 1e4, 1e4, 1e6, 1e6, 1e6], 6)  # [rad⁻², m⁻²]
    info[6 * 1 + 2] = 1e-2  # the head's spin about z: unmeasured
    Sigma = np.diag(1.0 / info)
    Delta = np.zeros(36)
    Delta[2::6] = 0.05  # every limb turns 0.05 rad about the vertical through the origin
    Delta[6 * 1 + 2] = 0.0  # the head's measurement says "no spin", but with no weight
    plain = V @ articulated_coordinates(V, Sigma, Delta)
    prior = joint_rotation_prior(PAIRS, 6, Sigma, weight=1e-2)
    with_prior = V @ articulated_coordinates(V, Sigma, Delta, prior)
    assert abs(plain[6 + 2]) < 1e-3  # [002 eq. 9] alone: the head stays, the neck twists
    assert abs(with_prior[6 + 2] - 0.05) < 1e-3  # with the prior it follows the torso
    measured = np.ones(36, dtype=bool)
    measured[6 + 2] = False
    assert np.allclose(with_prior[measured], plain[measured], atol=1e-4)
    assert np.allclose(prior, prior.T) and np.all(np.linalg.eigvalsh(prior) > -1e-9)


def test_bad_joints_are_refused():
    with pytest.raises(ConfigError, match="one limb pair"):
        joint_constraint_matrix(JOINTS, PAIRS[:3], 6)
    with pytest.raises(ConfigError, match="one limb pair"):
        joint_constraint_matrix(JOINTS, PAIRS + 3, 6)
