"""A linear SVM trained in the primal by Newton's method, on dense float32 samples.

The problem is LIBLINEAR's L2-regularised, L2-loss (squared hinge) primal,
the one scikit-learn's ``LinearSVC(dual=False)`` solves, its intercept
regularised like a weight (``intercept_scaling = 1``):

    min over (w, b) of  1/2 (|w|^2 + b^2) + sum_i c_i max(0, 1 - y_i (w . x_i + b))^2

It is strictly convex, so its minimum is unique and any solver reaches the
same classifier; this one is the modified finite Newton method of Keerthi
and DeCoste (2005): on the samples inside the margin the objective is
quadratic, its (generalised) Hessian I + 2 X_I^T C_I X_I is inverted by
conjugate gradients from matrix-vector products (BLAS on float32 rows, no
copy to LIBLINEAR's sparse format), then a backtracking line search. It can
start from a previous solution (hard-negative mining refits on a growing
set), which takes a few Newton steps instead of a dozen.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from servo.errors import ConfigError


def balanced_costs(y: np.ndarray, c: float) -> np.ndarray:
    """(N,) per-sample costs c * N / (2 N_class): scikit-learn's class_weight="balanced"."""
    y = np.asarray(y)
    n_pos, n_neg = int(np.sum(y > 0)), int(np.sum(y < 0))
    if n_pos == 0 or n_neg == 0 or n_pos + n_neg != len(y):
        raise ConfigError(
            f"linear SVM: labels must be +1 or -1 with both present, got {n_pos} positive "
            f"and {n_neg} negative of {len(y)}"
        )
    return np.where(y > 0, c * len(y) / (2 * n_pos), c * len(y) / (2 * n_neg)).astype(np.float32)


def fit_linear_svm(
    x: np.ndarray,
    y: np.ndarray,
    costs: np.ndarray,
    start: tuple[np.ndarray, float] | None = None,
    tol: float = 1e-5,
    max_newton: int = 100,
) -> tuple[np.ndarray, float]:
    """(w (D,) float32, b) minimising the objective of the module docstring.

    x: (N, D) samples; y: (N,) labels +1 / -1; costs: (N,) c_i > 0
    (balanced_costs); start: (w, b) to start from (default zero). Stops
    when the gradient's norm falls below ``tol`` times its norm at zero.
    """
    x = np.ascontiguousarray(x, np.float32)
    if x.ndim != 2 or len(y) != len(x) or len(costs) != len(x):
        raise ConfigError(
            f"linear SVM: need x (N, D) with N labels and costs, got {x.shape}, "
            f"{np.shape(y)}, {np.shape(costs)}"
        )
    y = np.asarray(y, np.float32)
    costs = np.asarray(costs, np.float32)
    d = x.shape[1]
    cy = costs * y
    g0 = _augmented(-2.0 * (cy @ x), -2.0 * cy.sum())  # the gradient at zero
    stop = tol * float(np.linalg.norm(g0))
    w = np.zeros(d + 1, np.float32)
    if start is not None:
        w[:d], w[d] = start[0], start[1]

    def evaluate(w):
        margin = 1.0 - y * (x @ w[:d] + w[d])
        inside = np.flatnonzero(margin > 0)
        m = margin[inside]
        f = 0.5 * float(w @ w) + float(np.dot(costs[inside], m * m))
        a = cy[inside] * m
        g = w - 2.0 * _augmented(a @ x[inside], a.sum())
        return f, g, inside

    f, g, inside = evaluate(w)
    for _ in range(max_newton):
        g_norm = float(np.linalg.norm(g))
        if g_norm <= stop:
            break
        hessian_times = partial(_hessian_times, x[inside], 2.0 * costs[inside])
        step = _conjugate_gradients(hessian_times, -g, 0.1 * g_norm, d + 1)
        slope, t = float(g @ step), 1.0
        while True:
            w_new = w + t * step
            f_new, g_new, inside_new = evaluate(w_new)
            if f_new <= f + 0.01 * t * slope:
                break
            t *= 0.5
            if t < 1e-6:  # no descent left at float32 precision: this is the minimum
                return w[:d].copy(), float(w[d])
        w, f, g, inside = w_new, f_new, g_new, inside_new
    return w[:d].copy(), float(w[d])


def _hessian_times(x_inside: np.ndarray, costs2: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(I + 2 X_I^T C_I X_I) v over the samples inside the margin, x augmented by 1."""
    t = costs2 * (x_inside @ v[:-1] + v[-1])
    return v + _augmented(t @ x_inside, t.sum())


def _augmented(v: np.ndarray, last) -> np.ndarray:
    """(D + 1,) float32: v then ``last`` (float32 throughout: a float64 vector would
    make every product with the float32 samples copy them to float64)."""
    out = np.empty(len(v) + 1, np.float32)
    out[:-1], out[-1] = v, last
    return out


def _conjugate_gradients(a_times, b: np.ndarray, tol: float, max_steps: int) -> np.ndarray:
    """x with |A x - b| <= tol for a symmetric positive definite A given by ``a_times``."""
    x = np.zeros_like(b)
    r = b.copy()
    p = r.copy()
    rr = float(r @ r)
    for _ in range(max_steps):
        ap = a_times(p)
        alpha = rr / float(p @ ap)
        x += alpha * p
        r -= alpha * ap
        rr_new = float(r @ r)
        if rr_new <= tol * tol:
            break
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x
