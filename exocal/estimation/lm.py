"""Levenberg-Marquardt on the normal equations: one damped step and one acceptance rule for every solver.

The joint hand-eye problem has thousands of residuals but only ~20 parameters,
so forming ``J^T W J`` (P x P) is far cheaper than the SVD of ``J`` that a
general trust-region solver does each iteration.

Three solvers share the rule here: :func:`levenberg_marquardt` (the rigid chain),
the FK-error solve (:mod:`exocal.handeye.fk_errors`, a Schur complement over per-frame
deviations) and the photometric board fit (:mod:`exocal.baseboard.photometric`, bounded blur).
Each one builds its own normal equations; all of them

* damp them the Marquardt way, ``A + lam * diag(A)`` (:func:`marquardt_diagonal`,
  :func:`marquardt_step`),
* accept a step when its cost is finite and not higher (:func:`accepts`), after which
  ``lam`` falls tenfold (to a floor); a rejected or unsolvable step raises it tenfold
  (:class:`Damping`, :func:`damped_search`),
* stop when an accepted step lowers the cost by less than ``rel_tol`` of it (:func:`small_decrease`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from exocal.geometry.se3 import Array

S = TypeVar("S")

#: Lower bound of the diagonal used for damping (a parameter with no gradient still gets a finite step).
DIAGONAL_FLOOR = 1e-12
#: Factor by which ``lam`` falls after an accepted step and rises after a rejected one.
LAMBDA_FACTOR = 10.0
#: Relative cost decrease below which an accepted step counts as converged.
REL_TOL = 1e-10


@dataclass(frozen=True)
class LMResult:
    x: Array  # (P,) solution
    cost: float  # final 0.5 * sum of (robustified) squared residuals
    initial_cost: float  # the same at x0
    n_evaluations: int  # residual evaluations
    iterations: int  # linearisations (Jacobian evaluations)
    converged: bool  # stopped by the convergence test, not by max_iterations


@dataclass
class Damping:
    """Marquardt's ``lam``: down by LAMBDA_FACTOR after an accepted step (not below ``lam_min``), up after
    a rejected one; ``max_tries`` damped steps per linearisation before giving up."""

    lam: float = 1e-3
    lam_min: float = 1e-12
    max_tries: int = 20

    def accepted(self) -> None:
        self.lam = max(self.lam / LAMBDA_FACTOR, self.lam_min)

    def rejected(self) -> None:
        self.lam *= LAMBDA_FACTOR


def marquardt_diagonal(A: Array) -> Array:
    """(..., P, P) ``diag(max(diag(A), DIAGONAL_FLOOR))`` of (..., P, P) normal matrices."""
    d = np.maximum(np.einsum("...ii->...i", A), DIAGONAL_FLOOR)
    return d[..., :, None] * np.eye(A.shape[-1])


def marquardt_step(A: Array, g: Array, lam: float) -> Array:
    """(P,) step ``dx`` solving ``(A + lam diag(A)) dx = -g`` for the (P, P) normal matrix ``A`` and the
    (P,) gradient ``g = J^T W r``. Solved in Jacobi-scaled form (parameters of any unit are conditioned
    alike); raises ``numpy.linalg.LinAlgError`` when singular."""
    s = np.sqrt(np.maximum(np.diag(A), DIAGONAL_FLOOR))
    As = A / np.outer(s, s) + lam * np.eye(len(s))
    return np.asarray(-np.linalg.solve(As, g / s) / s, dtype=np.float64)


def accepts(cost: float, cost_new: float) -> bool:
    """The acceptance rule: a finite cost that is not higher."""
    return bool(np.isfinite(cost_new) and cost_new <= cost)


def small_decrease(cost: float, cost_new: float, rel_tol: float = REL_TOL) -> bool:
    """The convergence test of an accepted step: it lowered the cost by at most ``rel_tol`` of it."""
    return cost - cost_new <= rel_tol * max(cost, 1e-300)


@dataclass(frozen=True)
class Search(Generic[S]):
    """Outcome of one :func:`damped_search`: the accepted candidate (None: no step was accepted)."""

    candidate: S | None
    cost: float  # cost of the accepted candidate, else the old cost
    n_evaluations: int


def damped_search(damping: Damping, cost: float, attempt: Callable[[float], tuple[S, float]]) -> Search[S]:
    """Try damped steps at rising ``lam`` until one is accepted (or ``damping.max_tries`` are spent).

    ``attempt(lam)`` builds the damped step, evaluates it and returns (candidate, its cost); it may raise
    ``numpy.linalg.LinAlgError`` for a singular damped system (then ``lam`` rises, nothing is evaluated).
    """
    n_eval = 0
    for _ in range(damping.max_tries):
        try:
            candidate, cost_new = attempt(damping.lam)
        except np.linalg.LinAlgError:
            damping.rejected()
            continue
        n_eval += 1
        if accepts(cost, cost_new):
            damping.accepted()
            return Search(candidate, cost_new, n_eval)
        damping.rejected()
    return Search(None, cost, n_eval)


def point_weights(r: Array, loss: str, f_scale: float) -> Array:
    """IRLS weights per residual; residuals come in (u, v) pairs that share one weight."""
    if loss == "linear":
        return np.ones_like(r)
    if loss != "cauchy":
        raise ValueError(f"loss must be 'linear' or 'cauchy', got {loss!r}")
    s = (r.reshape(-1, 2) ** 2).sum(axis=1) / f_scale**2
    return np.repeat(1.0 / (1.0 + s), 2)


def robust_cost(r: Array, loss: str, f_scale: float) -> float:
    if loss == "linear":
        return 0.5 * float(r @ r)
    s = (r.reshape(-1, 2) ** 2).sum(axis=1) / f_scale**2
    return 0.5 * f_scale**2 * float(np.log1p(s).sum())


def levenberg_marquardt(
    fun: Callable[[Array], Array],
    jac: Callable[[Array], Array],
    x0: Array,
    loss: str = "linear",
    f_scale: float = 1.0,
    max_iterations: int = 100,
    rel_tol: float = REL_TOL,
) -> LMResult:
    """Minimise the (robust) sum of squares of ``fun(x)`` (M,) with Jacobian ``jac(x)`` (M, P).

    ``converged`` is False when ``max_iterations`` linearisations passed without the convergence test
    (a small decrease, a negligible step, or no step lowering the cost any more) being met.
    """
    x = np.asarray(x0, dtype=np.float64).copy()
    r = fun(x)
    cost = initial = robust_cost(r, loss, f_scale)
    damping = Damping()
    nfev = 1
    converged = False
    iterations = 0
    for _ in range(max_iterations):
        iterations += 1
        J = jac(x)
        JtW = J.T if loss == "linear" else J.T * point_weights(r, loss, f_scale)  # linear: all weights 1
        A = JtW @ J
        g = JtW @ r

        def attempt(lam: float, x: Array = x, A: Array = A, g: Array = g) -> tuple[tuple[Array, Array, Array], float]:
            dx = marquardt_step(A, g, lam)
            r_new = fun(x + dx)
            return (x + dx, r_new, dx), robust_cost(r_new, loss, f_scale)

        found = damped_search(damping, cost, attempt)
        nfev += found.n_evaluations
        if found.candidate is None:  # no step lowers the cost: a minimum (to the precision of the model)
            converged = True
            break
        x_new, r, dx = found.candidate
        small = small_decrease(cost, found.cost, rel_tol) or bool(
            np.linalg.norm(dx) <= 1e-12 * (np.linalg.norm(x_new) + 1e-12)
        )
        x, cost = x_new, found.cost
        if small:
            converged = True
            break
    return LMResult(x, cost, initial, nfev, iterations, converged)
