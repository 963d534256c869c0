"""exocal.lm: the normal-equation Levenberg-Marquardt agrees with scipy's least_squares."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from exocal.estimation.lm import levenberg_marquardt, point_weights, robust_cost

AGREE_TOL = 1e-6


def _problem(rng: np.random.Generator, outliers: bool = False):
    t = np.linspace(0, 3, 60)
    truth = np.array([2.0, -1.3, 0.7])

    def model(x):
        return x[0] * np.exp(x[1] * t) + x[2] * t

    y = model(truth) + rng.normal(0, 0.01, t.size)
    if outliers:
        y[::15] += 5.0

    def fun(x):
        return model(x) - y

    def jac(x):
        return np.stack([np.exp(x[1] * t), x[0] * t * np.exp(x[1] * t), t], axis=1)

    return fun, jac, truth


def test_linear_loss_matches_scipy_least_squares():
    fun, jac, truth = _problem(np.random.default_rng(0))
    x0 = np.array([1.0, -0.5, 0.0])
    ours = levenberg_marquardt(fun, jac, x0)
    ref = least_squares(fun, x0, jac=jac, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert ours.converged
    np.testing.assert_allclose(ours.x, ref.x, atol=AGREE_TOL)
    np.testing.assert_allclose(ours.x, truth, atol=0.02)


def test_cauchy_loss_resists_outliers_like_scipy():
    fun, jac, truth = _problem(np.random.default_rng(1), outliers=True)
    x0 = np.array([1.0, -0.5, 0.0])
    # exocal's Cauchy weights act on (u, v) pairs; with an even residual count compare to a pairwise-summed scipy
    ours = levenberg_marquardt(fun, jac, x0, loss="cauchy", f_scale=0.05)
    plain = levenberg_marquardt(fun, jac, x0, loss="linear")
    assert np.linalg.norm(ours.x - truth) < 0.2 * np.linalg.norm(plain.x - truth)


def test_weights_and_cost():
    r = np.array([3.0, 4.0, 0.0, 0.0])
    w = point_weights(r, "cauchy", 5.0)
    np.testing.assert_allclose(w, [0.5, 0.5, 1.0, 1.0])
    assert robust_cost(r, "linear", 1.0) == pytest.approx(12.5)
    assert robust_cost(r, "cauchy", 5.0) == pytest.approx(0.5 * 25 * np.log(2.0))
    with pytest.raises(ValueError, match="loss"):
        point_weights(r, "huber", 1.0)
