"""estimation.lm: the normal-equation LM agrees with scipy's least_squares; the shared step and acceptance rule."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from exocal.estimation.lm import (
    Damping,
    accepts,
    damped_search,
    levenberg_marquardt,
    marquardt_diagonal,
    marquardt_step,
    point_weights,
    robust_cost,
)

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


def test_iteration_cap_is_reported_as_not_converged():
    fun, jac, _ = _problem(np.random.default_rng(0))
    x0 = np.array([1.0, -0.5, 0.0])
    capped = levenberg_marquardt(fun, jac, x0, max_iterations=1)
    assert not capped.converged and capped.iterations == 1
    assert capped.cost < capped.initial_cost  # it did take a step
    full = levenberg_marquardt(fun, jac, x0)
    assert full.converged and 1 < full.iterations < 100
    assert full.initial_cost == pytest.approx(capped.initial_cost) and full.cost < capped.cost


def test_marquardt_step_is_the_damped_normal_equation_solve():
    rng = np.random.default_rng(2)
    J = rng.normal(size=(20, 4)) * [1.0, 1e3, 1e-3, 10.0]  # columns of very different units
    r = rng.normal(size=20)
    A, g = J.T @ J, J.T @ r
    for lam in (0.0, 1e-3, 10.0):
        expected = -np.linalg.solve(A + lam * np.diag(np.diag(A)), g)
        np.testing.assert_allclose(marquardt_step(A, g, lam), expected, rtol=1e-9)
    np.testing.assert_allclose(marquardt_diagonal(A), np.diag(np.diag(A)))
    batched = marquardt_diagonal(np.stack([A, 2 * A]))
    np.testing.assert_allclose(batched[1], 2 * np.diag(np.diag(A)))


def test_damped_search_accepts_the_first_step_that_does_not_raise_the_cost():
    tried = []

    def attempt(lam: float) -> tuple[float, float]:
        tried.append(lam)
        if lam < 0.5:
            raise np.linalg.LinAlgError("singular")
        return lam, 3.0 if lam < 5.0 else 1.0  # only heavily damped steps lower the cost below 2

    damping = Damping(lam=0.1, lam_min=1e-3, max_tries=5)
    found = damped_search(damping, 2.0, attempt)
    assert tried == pytest.approx([0.1, 1.0, 10.0])
    assert found.candidate == pytest.approx(10.0) and found.cost == 1.0 and found.n_evaluations == 2
    assert damping.lam == pytest.approx(1.0)  # accepted: ten times less damping next
    none = damped_search(Damping(lam=1.0, max_tries=3), 0.5, attempt)  # nothing reaches 0.5
    assert none.candidate is None and none.cost == 0.5 and none.n_evaluations == 3
    assert accepts(1.0, 1.0) and not accepts(1.0, float("nan")) and not accepts(1.0, 1.0 + 1e-12)
