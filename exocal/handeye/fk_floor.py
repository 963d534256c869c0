"""The static corner floor (:func:`exocal.handeye.chain.static_floor`) of the FK-error model
(:mod:`exocal.handeye.fk_errors`): the same two patterns (markers grown by a common number of pixels;
with the print scale fixed, the board scaled), sized and propagated in that model itself.

Both steps of the floor depend on which model absorbs the patterns. In the FK-error model each frame's
deviation ``d_i`` takes up most of a marker-size or board-size bias (in one view both look like the
board a little nearer or farther), so (1) the part that shows in the residuals is the pattern minus what
the globals *and* the deviations absorb, and the residuals it is sized from are that model's own (each
frame's estimated deviation applied: the rigid-chain residuals at the same globals carry the FK deviations
themselves, which project onto the patterns); (2) the globals move by the pattern's pull minus what the
deviations take up, ``S^-1 (Jg^T - sum_i W_i U_i^-1 Jd_i^T) A`` with the Schur complement ``S``. Sizing from
the rigid rows and propagating ``S^-1 Jg^T A`` (the earlier floor) reported a camera position 1-sigma of
3.56 mm for a 0.40 mm RMS error on the 1080p MuJoCo Panda with 2e-4 rad joint noise (30 trials); with this
floor it is 0.43 mm (docs/benchmarks.md, "FK-noise camera sigma").
"""

from __future__ import annotations

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.uncertainty import sized_pattern_covariance
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainModel, marker_growth, marker_squares
from exocal.handeye.fk_deviation import DeviationModel


def fk_static_floor(pb: DeviationModel, x: Array, D: Array, info: Array) -> Array:
    """(P, P) the static floor of the FK-error solve's globals at ``x`` with the per-frame deviations ``D``
    (F, 4, 4) and the prior information ``info`` (F, 6, 6) [px^2 per unit^2] (see the module docstring).
    Zero for data that are not markers (:func:`exocal.handeye.chain.marker_squares`)."""
    model = pb.model(D)  # the chain with each frame's deviation applied
    X = np.asarray(pb.data.object_points_m, dtype=np.float64)
    P = len(x)
    if not marker_squares(X):
        return np.zeros((P, P))
    Jg, Jd, _ = pb.linearise(x, D)
    N = len(Jd)
    patterns = [marker_growth(model, x).reshape(-1)]
    if not pb.free_scale:  # the print scale's Jacobian column: the board scaled about its origin
        scaled = ChainModel(model.data, model.unknowns(x), pb.free_intr, True)
        patterns.append(scaled.jacobian(scaled.x0())[:, -1])
    A = np.stack(patterns, axis=1)  # (2N, k)
    k = A.shape[1]
    Jg3 = Jg.reshape(N, 2, -1)
    U = pb.sums(np.einsum("nki,nkj->nij", Jd, Jd)) + info  # (F, 6, 6)
    W = pb.sums(np.einsum("nkp,nkj->npj", Jg3, Jd))  # (F, P, 6)
    try:
        Ui = np.linalg.inv(U)
        WUi = np.einsum("fpj,fjk->fpk", W, Ui)
        S_inv = np.linalg.inv(Jg.T @ Jg - np.einsum("fpk,fqk->pq", WUi, W))
    except np.linalg.LinAlgError as exc:
        raise SolveError("the FK-error solve is singular: the poses do not constrain every unknown") from exc
    bd = pb.sums(np.einsum("nki,nkc->nic", Jd, A.reshape(N, 2, k)))  # (F, 6, k)
    G = S_inv @ (Jg.T @ A - np.einsum("fpj,fjc->pc", WUi, bd))  # (P, k) globals per unit of each pattern
    dd = np.einsum("fjk,fkc->fjc", Ui, bd - np.einsum("fpj,pc->fjc", W, G))  # (F, 6, k) deviations
    absorbed = Jg @ G + np.einsum("nkj,njc->nkc", Jd, dd[pb.frame_index]).reshape(2 * N, k)
    r = model.residuals(x)
    cov, _, _ = sized_pattern_covariance(A, A - absorbed, G, r, np.repeat(pb.frame_index, 2))
    return np.asarray(cov, dtype=np.float64)
