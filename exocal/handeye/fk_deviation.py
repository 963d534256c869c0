"""The FK-error model's pieces (:mod:`exocal.handeye.fk_errors`): the chain with per-frame robot motion
deviations ``B_i Exp(d_i)`` (cost with the deviation prior, Jacobians, per-frame sums) and its normal
equations with the deviations eliminated per frame (Schur complement)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.lm import marquardt_diagonal
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, Unknowns
from exocal.handeye.chain_model import cross_rows


class DeviationModel:
    """The chain with per-frame robot motion deviations ``B_i Exp(d_i)``: cost, linearisation, per-frame sums."""

    def __init__(self, data: ChainData, init: Unknowns, free_intr: tuple[int, ...], free_scale: bool) -> None:
        self.data = data
        self.init = init
        self.free_intr = free_intr
        self.free_scale = free_scale
        self.frame_index = data.frame_index
        if np.any(np.diff(data.frame_index) < 0):
            raise SolveError("internal: observations must be grouped by frame")
        self.starts = np.flatnonzero(np.r_[True, np.diff(data.frame_index) != 0])
        self.B0_inv = np.stack([se3.invert(b) for b in data.B])

    def model(self, D: Array) -> ChainModel:
        """Chain model with the per-frame deviations (F, 4, 4) folded into B."""
        return ChainModel(dataclasses.replace(self.data, B=self.data.B @ D), self.init, self.free_intr, self.free_scale)

    def cost(self, x: Array, D: Array, info: Array) -> tuple[float, Array, Array]:
        """Pixel SSR plus the prior ``sum_i d_i^T info_i d_i`` (info (F, 6, 6) in px^2 per unit^2)."""
        r = self.model(D).residuals(x)
        d = se3.log6(D)
        return float(r @ r + np.einsum("fi,fij,fj->", d, info, d)), r, d

    def linearise(self, x: Array, D: Array) -> tuple[Array, Array, Array]:
        """Global Jacobian (2N, P), deviation Jacobian (N, 2, 6) at x, D."""
        lin = self.model(D).linearisation(x)
        # right perturbation of B': dP/dd = R_A^T R_B' [-hat(X_link), I] (se3.point_right_jacobian), so
        # d(uv)/dd = [-(d_uv_d_X_fixed) hat(X_link), d_uv_d_X_fixed]
        DM = lin.d_uv_d_X_fixed
        Jd = np.concatenate([-cross_rows(DM, lin.X_fixed_m), DM], axis=2)
        return lin.J, Jd, lin.P_cam_m

    def sums(self, per_point: Array) -> Array:
        """Sum (N, ...) per-point arrays over each frame -> (F, ...)."""
        return np.add.reduceat(per_point, self.starts, axis=0)

    def normal_equations(self, x: Array, D: Array, r: Array, d: Array, info: Array) -> SchurSystem:
        """The Gauss-Newton normal equations at x, D (residuals r (2N,), deviations d (F, 6), prior info)."""
        Jg, Jd, _ = self.linearise(x, D)
        N = len(Jd)
        Jg3 = Jg.reshape(N, 2, -1)
        U = self.sums(np.einsum("nki,nkj->nij", Jd, Jd)) + info
        W = self.sums(np.einsum("nkp,nkj->npj", Jg3, Jd))  # (F, P, 6)
        bd = self.sums(np.einsum("nki,nk->ni", Jd, r.reshape(N, 2))) + np.einsum("fij,fj->fi", info, d)  # (F, 6)
        return SchurSystem(Jg.T @ Jg, Jg.T @ r, U, W, bd)


@dataclass
class SchurSystem:
    """Normal equations of globals (P) and per-frame deviations (F x 6): ``[[Hgg, W^T], [W, U]]``."""

    Hgg: Array  # (P, P)
    bg: Array  # (P,)
    U: Array  # (F, 6, 6) per-frame deviation blocks (prior included)
    W: Array  # (F, P, 6) globals x deviations
    bd: Array  # (F, 6)

    def undamped_schur(self) -> Array:
        """(P, P) the globals' normal matrix with the deviations eliminated, undamped: the covariance's."""
        WUi = np.einsum("fpj,fjk->fpk", self.W, np.linalg.inv(self.U))
        return np.asarray(self.Hgg - np.einsum("fpk,fqk->pq", WUi, self.W), dtype=np.float64)

    def step(self, lam: float) -> tuple[Array, Array]:
        """Marquardt-damped step (globals (P,), deviations (F, 6)), the deviations eliminated per frame."""
        Ui = np.linalg.inv(self.U + lam * marquardt_diagonal(self.U))
        WUi = np.einsum("fpj,fjk->fpk", self.W, Ui)
        schur = self.Hgg - np.einsum("fpk,fqk->pq", WUi, self.W)
        rhs = self.bg - np.einsum("fpk,fk->p", WUi, self.bd)
        dg = -np.linalg.solve(schur + lam * marquardt_diagonal(self.Hgg), rhs)
        dd = -np.einsum("fij,fj->fi", Ui, self.bd + np.einsum("fpj,p->fj", self.W, dg))
        return dg, dd
