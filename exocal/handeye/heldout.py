"""Held-out scores of a candidate solve model: k interleaved folds, each fitted from the all-frames solution.

A fold's fit starts at the candidate's all-frames solution (so it costs a few iterations) and predicts
the frames it did not see through the rigid chain: what a user predicts at run time from the robot's
FK. The folds are independent of each other: :func:`fold_work` runs one as a task of
:class:`exocal.estimation.fork_pool.ForkPool` (:func:`exocal.handeye.model_selection.select`), and
:func:`pooled` adds them up in fold order, exactly as :func:`heldout` does one after another.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.lm import levenberg_marquardt
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, Unknowns
from exocal.handeye.fk_errors import refine_with_fk_errors
from exocal.handeye.model_candidates import Candidate, joint_jacobians

#: Number of folds of the held-out score.
FOLDS = 4
#: Fold fits start at the all-frames solution: fewer iterations and EM rounds suffice.
FOLD_MAX_ITERATIONS = 30
FOLD_REL_TOL = 1e-6
FOLD_EM_ROUNDS = 4
#: A fold fit's last EM round takes 2 steps like the others (the all-frames fit converges its last round:
#: :func:`exocal.handeye.fk_errors.refine_with_fk_errors`). Converging it in the folds too changed no choice on the
#: real capture or in `bench_solve --only selection`, and took the offsets draws 1.065, 1.026, 1.012, 1.036 ->
#: 1.065, 1.026, 1.052, 1.057 (docs/benchmarks.md, stop 18).
FOLD_CONVERGE_LAST = False


def fold_fit(data: ChainData, u0: Unknowns, c: Candidate, motion_jacobians: Array | None = None) -> Unknowns:
    """A fold's fit from the all-frames solution ``u0``: the solution only (no covariance), looser tolerances."""
    m = ChainModel(data, u0, c.free_intrinsics, c.free_scale)
    sol = levenberg_marquardt(m.residuals, m.jacobian, m.x0(), max_iterations=FOLD_MAX_ITERATIONS, rel_tol=FOLD_REL_TOL)
    if not np.all(np.isfinite(sol.x)):
        raise SolveError("a fold's solve diverged")
    u = m.unknowns(sol.x)
    if not c.fk_errors:
        return u
    jac = joint_jacobians(c, motion_jacobians)
    fk = refine_with_fk_errors(
        data,
        u,
        c.free_intrinsics,
        c.free_scale,
        em_rounds=FOLD_EM_ROUNDS,
        motion_jacobians=jac,
        converge_last=FOLD_CONVERGE_LAST,
    )
    return fk.refined.unknowns


def folds(n_frames: int, k: int = FOLDS) -> list[np.ndarray]:
    """Frame numbers of each fold's held-out set: every k-th frame (frame i in fold i mod k)."""
    return [np.arange(f, n_frames, k) for f in range(min(k, n_frames))]


def predict_rms(data: ChainData, u: Unknowns) -> tuple[float, Array, Array]:
    """Rigid-chain prediction of ``data`` under ``u``: (RMS [px], (F,) frame RMS, (F,) corner counts)."""
    m = ChainModel(data, u, (), False)
    sq = np.sum(m.residuals(m.x0()).reshape(-1, 2) ** 2, axis=1)
    n = np.bincount(data.frame_index, minlength=data.n_frames)
    frame_ss = np.bincount(data.frame_index, sq, data.n_frames)
    return float(np.sqrt(sq.mean())), np.sqrt(frame_ss / np.maximum(n, 1)), n.astype(np.float64)


def heldout(
    data: ChainData,
    u_full: Unknowns,
    c: Candidate,
    k: int = FOLDS,
    motion_jacobians: Array | None = None,
    fold_fits: list[FoldFit] | None = None,
) -> tuple[float, Array]:
    """(pooled held-out RMS [px], (F,) per-frame held-out RMS) of candidate ``c`` over ``k`` folds, each fold
    fitted from the all-frames solution ``u_full`` (``fold_fits``: gets each fold's held-out frames and solution)."""
    scores = (fold_score(data, u_full, c, test, motion_jacobians) for test in folds(data.n_frames, k))
    return pooled(data.n_frames, k, scores, fold_fits)


#: A fold's score: ((T,) frame RMS [px], (T,) corner counts) of its held-out frames, and the fold fit's solution.
FoldScore = tuple[Array, Array, Unknowns]
#: A fold fit: ((T,) the frame numbers it held out, its solution).
FoldFit = tuple[np.ndarray, Unknowns]


def fold_score(
    data: ChainData, u_full: Unknowns, c: Candidate, test: np.ndarray, motion_jacobians: Array | None = None
) -> FoldScore:
    """((T,) frame RMS [px], (T,) corner counts, the fold fit's solution) of the held-out frames ``test``
    predicted by the fold fit on the other frames (started from the all-frames solution ``u_full``)."""
    train = np.setdiff1d(np.arange(data.n_frames), test)
    jac = None if motion_jacobians is None else motion_jacobians[train]
    u = fold_fit(data.subset(train), u_full, c, jac)
    _, rms_f, n_f = predict_rms(data.subset(test), u)
    return rms_f, n_f, u


def pooled(
    n_frames: int, k: int, fold_scores: Iterator[FoldScore], fold_fits: list[FoldFit] | None = None
) -> tuple[float, Array]:
    """:func:`heldout` from the folds' :func:`fold_score` in fold order (inf at the first that fails);
    ``fold_fits`` gets each fold's held-out frames and solution (emptied when a fold fails)."""
    scored: list[tuple[np.ndarray, Array, Array]] = []
    for test in folds(n_frames, k):
        try:
            rms_f, n_f, u = next(fold_scores)
        except (SolveError, np.linalg.LinAlgError):
            if fold_fits is not None:
                fold_fits.clear()
            return float("inf"), pool(n_frames, scored)[1]
        if fold_fits is not None:
            fold_fits.append((test, u))
        scored.append((test, rms_f, n_f))
    return pool(n_frames, scored)


def pool(n_frames: int, scored: Iterable[tuple[np.ndarray, Array, Array]]) -> tuple[float, Array]:
    """(pooled RMS [px] over every held-out corner, (F,) per-frame RMS, inf where not held out) from each fold's
    (held-out frame numbers, (T,) their RMS [px], (T,) their corner counts)."""
    ss = 0.0
    count = 0
    frame_rms = np.full(n_frames, np.inf)
    for test, rms_f, n_f in scored:
        frame_rms[test] = rms_f
        ss += float(np.sum(rms_f**2 * n_f))
        count += int(n_f.sum())
    return float(np.sqrt(ss / max(count, 1))), frame_rms


#: A fold fit for the pool: (candidate, its all-frames solution, held-out frame numbers).
FoldTask = tuple[Candidate, Unknowns, np.ndarray]


def fold_work(data: ChainData, motion_jacobians: Array | None, task: FoldTask) -> FoldScore:
    """:func:`fold_score` of a task (``motion_jacobians`` of all frames, used by a joint-space FK prior only)."""
    c, u, test = task
    return fold_score(data, u, c, test, motion_jacobians)
