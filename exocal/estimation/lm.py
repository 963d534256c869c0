"""A small Levenberg-Marquardt solver on the normal equations, with an optional Cauchy loss (IRLS).

The joint hand-eye problem has thousands of residuals but only ~20 parameters,
so forming ``J^T W J`` (P x P) is far cheaper than the SVD of ``J`` that a
general trust-region solver does each iteration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from exocal.geometry.se3 import Array


@dataclass(frozen=True)
class LMResult:
    x: Array
    cost: float  # 0.5 * sum of (robustified) squared residuals
    n_evaluations: int
    converged: bool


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
    rel_tol: float = 1e-10,
) -> LMResult:
    """Minimise the (robust) sum of squares of ``fun(x)`` (M,) with Jacobian ``jac(x)`` (M, P)."""
    x = np.asarray(x0, dtype=np.float64).copy()
    r = fun(x)
    cost = robust_cost(r, loss, f_scale)
    lam = 1e-3
    nfev = 1
    converged = False
    for _ in range(max_iterations):
        J = jac(x)
        w = point_weights(r, loss, f_scale)
        JtW = J.T * w
        A = JtW @ J
        g = JtW @ r
        D = np.diag(np.maximum(np.diag(A), 1e-12))
        improved = False
        for _ in range(20):
            try:
                dx = -np.linalg.solve(A + lam * D, g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                continue
            x_new = x + dx
            r_new = fun(x_new)
            nfev += 1
            cost_new = robust_cost(r_new, loss, f_scale)
            if np.isfinite(cost_new) and cost_new <= cost:
                small = cost - cost_new <= rel_tol * max(cost, 1e-300)
                x, r, cost = x_new, r_new, cost_new
                lam = max(lam / 10.0, 1e-12)
                improved = True
                if small or np.linalg.norm(dx) <= 1e-12 * (np.linalg.norm(x) + 1e-12):
                    converged = True
                break
            lam *= 10.0
        if not improved or converged:
            converged = converged or not improved
            break
    return LMResult(x, cost, nfev, converged)
