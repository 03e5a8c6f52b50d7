"""The Newton-method linear SVM against scikit-learn's LinearSVC on the same problem."""

import numpy as np
import pytest

from servo.errors import ConfigError
from servo.recognition.linear_svm import balanced_costs, fit_linear_svm


def _problem(rng, n_pos=80, n_neg=400, dims=30):
    """Two overlapping Gaussian classes (not separable: samples on both sides of the margin)."""
    shift = rng.normal(0.0, 1.0, dims) * 0.4
    x = np.vstack([rng.normal(0, 1, (n_pos, dims)) + shift, rng.normal(0, 1, (n_neg, dims))])
    y = np.r_[np.ones(n_pos), -np.ones(n_neg)]
    return x.astype(np.float32), y


@pytest.mark.parametrize("c", [0.05, 1.0])
def test_minimum_is_liblinears(rng, c):
    """The same classifier as LinearSVC(dual=False, class_weight="balanced"): the
    problem is strictly convex, so both solvers must reach its one minimum."""
    from sklearn.svm import LinearSVC

    x, y = _problem(rng)
    ref = LinearSVC(C=c, class_weight="balanced", dual=False, tol=1e-10, max_iter=10000)
    ref.fit(x.astype(np.float64), y)
    w, b = fit_linear_svm(x, y, balanced_costs(y, c), tol=1e-7)
    decision, expected = x @ w + b, x @ ref.coef_[0] + ref.intercept_[0]
    assert np.abs(decision - expected).max() <= 1e-3 * np.abs(expected).max()
    assert b == pytest.approx(ref.intercept_[0], abs=1e-3 * abs(ref.intercept_[0]) + 1e-4)


def test_start_from_another_solution_reaches_the_same_minimum(rng):
    """Warm start (hard-negative mining refits on a grown set): the start does not matter."""
    x, y = _problem(rng)
    costs = balanced_costs(y, 0.5)
    w0, b0 = fit_linear_svm(x, y, costs, tol=1e-7)
    far = (rng.normal(0, 3, w0.shape).astype(np.float32), 5.0)
    w1, b1 = fit_linear_svm(x, y, costs, start=far, tol=1e-7)
    np.testing.assert_allclose(x @ w1 + b1, x @ w0 + b0, atol=1e-3)


def test_balanced_costs_weigh_each_class_equally():
    y = np.r_[np.ones(10), -np.ones(40)]
    c = balanced_costs(y, 2.0)
    assert c[y > 0].sum() == pytest.approx(c[y < 0].sum())
    assert c[0] == pytest.approx(2.0 * 50 / 20)  # scikit-learn: C * N / (2 N_class)


def test_bad_labels_are_named():
    with pytest.raises(ConfigError, match="both present"):
        balanced_costs(np.ones(5), 1.0)
    with pytest.raises(ConfigError, match=r"x \(N, D\)"):
        fit_linear_svm(np.zeros((4, 3)), np.r_[1.0, -1.0], np.ones(2))
