import numpy as np
import pytest

from servo.tracking.weighting import (
    HistoryWeighting,
    OneStepDistanceWeighting,
    TextureWeighting,
    UniformWeighting,
)

NAMES = ["colour", "motion", "ssd", "variation"]


def test_uniform_and_texture_presets():
    np.testing.assert_allclose(UniformWeighting().weights(NAMES, [None] * 4, None), 0.25)
    np.testing.assert_allclose(
        TextureWeighting(True).weights(NAMES, [None] * 4, None), [0.25, 0.3, 0.25, 0.2]
    )
    np.testing.assert_allclose(
        TextureWeighting(False).weights(NAMES, [None] * 4, None), [0.45, 0.2, 0.15, 0.2]
    )


def test_one_step_distance_weights_follow_eqs_11_12():
    pred = np.zeros(2)
    z = [np.array([1.0, 0.0]), np.array([0.0, 2.0]), np.array([4.0, 0.0]), None]
    w = OneStepDistanceWeighting().weights(NAMES, z, pred)
    d = np.array([1.0, 2.0, 4.0])
    e = d / d.sum()
    expected = (1 / e) / (1 / e).sum()
    np.testing.assert_allclose(w[:3], expected)
    assert w[3] == 0.0 and w.sum() == pytest.approx(1.0)


def test_history_weights_count_agreements_over_n_cycles():
    h = HistoryWeighting(threshold_px=3.0, cycles=2)
    a = [np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([10.0, 0.0]), np.array([2, 0.0])]
    # Cycle 1: colour agrees with motion and variation; motion with colour and
    # variation (|1-2| < 3); ssd with nobody; variation with colour, motion.
    w1 = h.weights(NAMES, a, None)
    np.testing.assert_allclose(w1, np.array([2, 2, 0, 2]) / 6)
    b = [np.array([0.0, 0.0]), None, np.array([1.0, 0.0]), np.array([50.0, 0])]
    h.weights(NAMES, b, None)  # cycle 2: colour and ssd agree
    c = [np.array([0.0, 0.0]), np.array([0.5, 0.0]), None, None]
    w3 = h.weights(NAMES, c, None)  # window of N = 2: cycle 1 forgotten
    np.testing.assert_allclose(w3, np.array([1 + 1, 0 + 1, 1 + 0, 0]) / 4)
