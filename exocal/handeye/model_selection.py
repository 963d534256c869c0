"""Choose the solve model by held-out prediction: k-fold over the frames, warm-started fits.

A candidate model is a choice of: rigid robot chain or per-pose FK errors
(:mod:`exocal.handeye.fk_errors`); the given intrinsics fixed or refined with a
distortion model; the board print scale free or fixed. Each candidate is fitted
on all frames, then on each of ``k`` folds' training frames (starting from the
all-frames solution, so a fold costs a few iterations), and scored by the RMS
[px] of the rigid-chain prediction of the frames it did not see: what a user
predicts at run time from the robot's FK. The chosen model is the simplest
(fewest parameters) whose held-out RMS is within ``TIE_TOLERANCE`` of the best
(:mod:`exocal.handeye.model_candidates`: the candidates, their scores and the choice).
A candidate's in-sample RMS is its own fitted model's residual (the FK-error model: every corner
with its frame's estimated deviation); the rigid-chain residual of the same fit is kept beside it.

Search (greedy, each fit warm-started from the previous one): every intrinsics choice
with the first scale choice; the other scale choices for the best of them; then the
FK-error model on the best ``FK_SHORTLIST`` rigid candidates (those fits cost the most).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.lm import levenberg_marquardt
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, RefineResult, Unknowns, refine
from exocal.handeye.fk_errors import FKRefineResult, fk_excess_statistic, fk_F_dofs, refine_with_fk_errors
from exocal.handeye.model_candidates import GIVEN, Candidate, CandidateScore, Selection, choose
from exocal.handeye.observations import chain_data
from exocal.vision import intrinsics
from exocal.vision.detect import BoardObservation

#: Number of folds of the held-out score.
FOLDS = 4
#: Fewer usable frames than this: no selection (the fold fits would be too weak to compare models).
MIN_FRAMES = 8
#: The FK-error model is tried on this many of the best rigid candidates.
FK_SHORTLIST = 1
#: Fold fits start at the all-frames solution: fewer iterations and EM rounds suffice.
FOLD_MAX_ITERATIONS = 30
FOLD_REL_TOL = 1e-6
FOLD_EM_ROUNDS = 4
#: Significance level of the test for robot FK errors when there are too few frames for folds.
FK_TEST_ALPHA = 1e-3


@dataclass(frozen=True)
class Fit:
    refined: RefineResult
    fk: FKRefineResult | None


def fit(
    data: ChainData,
    u0: Unknowns,
    c: Candidate,
    motion_jacobians: Array | None = None,
    fixed_scale: float = 1.0,
    max_iterations: int | None = None,
) -> Fit:
    """Fit one candidate from ``u0`` (linear loss); a fixed-scale candidate uses ``fixed_scale``."""
    u0 = _with_intrinsics_model(u0, c)
    if not c.free_scale:
        u0 = Unknowns(u0.T_cam_in_mount, u0.T_board_in_mount, u0.intrinsics, fixed_scale)
    cap = {} if max_iterations is None else {"max_iterations": max_iterations}
    rigid = refine(data, u0, c.free_intrinsics, c.free_scale, loss="linear", **cap)
    if not c.fk_errors:
        return Fit(rigid, None)
    fk = refine_with_fk_errors(
        data, rigid.unknowns, c.free_intrinsics, c.free_scale, motion_jacobians=motion_jacobians, **cap
    )
    return Fit(fk.refined, fk)


def fold_fit(data: ChainData, u0: Unknowns, c: Candidate, motion_jacobians: Array | None = None) -> Unknowns:
    """A fold's fit from the all-frames solution ``u0``: the solution only (no covariance), looser tolerances."""
    m = ChainModel(data, u0, c.free_intrinsics, c.free_scale)
    sol = levenberg_marquardt(m.residuals, m.jacobian, m.x0(), max_iterations=FOLD_MAX_ITERATIONS, rel_tol=FOLD_REL_TOL)
    if not np.all(np.isfinite(sol.x)):
        raise SolveError("a fold's solve diverged")
    u = m.unknowns(sol.x)
    if not c.fk_errors:
        return u
    fk = refine_with_fk_errors(
        data, u, c.free_intrinsics, c.free_scale, em_rounds=FOLD_EM_ROUNDS, motion_jacobians=motion_jacobians
    )
    return fk.refined.unknowns


def _with_intrinsics_model(u: Unknowns, c: Candidate) -> Unknowns:
    """Zero the distortion coefficients the candidate's model keeps out."""
    if c.intrinsics == GIVEN:
        return u
    intr = u.intrinsics.copy()
    free = set(intrinsics.DIST_MODELS[c.intrinsics])
    for k in range(5):
        if k not in free:
            intr[4 + k] = 0.0
    return Unknowns(u.T_cam_in_mount, u.T_board_in_mount, intr, u.board_scale)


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
    data: ChainData, full: Fit, c: Candidate, k: int = FOLDS, motion_jacobians: Array | None = None
) -> tuple[float, Array]:
    """(pooled held-out RMS [px], (F,) per-frame held-out RMS) of candidate ``c`` over ``k`` folds."""
    ss = 0.0
    count = 0
    frame_rms = np.full(data.n_frames, np.inf)
    for test in folds(data.n_frames, k):
        train = np.setdiff1d(np.arange(data.n_frames), test)
        jac = None if motion_jacobians is None else motion_jacobians[train]
        try:
            u = fold_fit(data.subset(train), full.refined.unknowns, c, jac)
        except (SolveError, np.linalg.LinAlgError):
            return float("inf"), frame_rms
        _, rms_f, n_f = predict_rms(data.subset(test), u)
        frame_rms[test] = rms_f
        ss += float(np.sum(rms_f**2 * n_f))
        count += int(n_f.sum())
    return float(np.sqrt(ss / max(count, 1))), frame_rms


def select(
    data: ChainData,
    u0: Unknowns,
    base: Sequence[Candidate],
    fk_choices: Sequence[bool],
    motion_jacobians: Array | None = None,
    k: int = FOLDS,
    fixed_scale: float = 1.0,
    max_iterations: int | None = None,
) -> tuple[Selection, Fit]:
    """Fit and score the candidates by ``k``-fold held-out RMS; (selection, all-frames fit of the chosen one)."""
    scores: list[CandidateScore] = []
    fits: dict[Candidate, Fit] = {}
    error: SolveError | None = None

    def run(c: Candidate, start: Unknowns) -> None:
        nonlocal error
        jac = motion_jacobians if c.fk_errors else None
        try:
            f = fit(data, start, c, jac, fixed_scale, max_iterations)
        except (SolveError, np.linalg.LinAlgError) as exc:
            error = exc if isinstance(exc, SolveError) else SolveError(f"{c.label}: the solve failed ({exc})")
            return
        fits[c] = f
        h, per = heldout(data, f, c, k, jac)
        own = f.refined.rms_px if f.fk is None else f.fk.corrected_rms_px
        scores.append(CandidateScore(c, h, own, per, f.refined.rms_px))

    def start_for(c: Candidate, prev: Candidate | None) -> Unknowns:
        u = fits[prev].refined.unknowns if prev in fits else u0
        if c.intrinsics != GIVEN:
            return u
        return Unknowns(u.T_cam_in_mount, u.T_board_in_mount, u0.intrinsics, u.board_scale)

    def best(pool: Sequence[Candidate]) -> Candidate | None:
        ok = [s for s in scores if s.candidate in pool]
        return min(ok, key=lambda s: s.heldout_rms_px).candidate if ok else None

    # greedy: each intrinsics choice at the first scale choice, the other scale choices for the best of
    # them, then the FK-error model on the best rigid one
    rigid: list[Candidate] = []
    if False in fk_choices:
        first_scale = base[0].free_scale
        prev: Candidate | None = None
        for c in [b for b in base if b.free_scale == first_scale]:
            run(c, start_for(c, prev))
            prev = c if c in fits else prev
        top = best(base)
        for c in [b for b in base if top is not None and b.intrinsics == top.intrinsics and b != top]:
            run(c, start_for(c, top))
        rigid = [s.candidate for s in sorted(scores, key=lambda s: s.heldout_rms_px)]
    if True in fk_choices:
        for c in rigid[:FK_SHORTLIST] if rigid else list(base):
            fc = Candidate(True, c.intrinsics, c.free_scale)
            run(fc, start_for(fc, c))
    if not fits:
        raise error or SolveError("every candidate model failed to solve")
    chosen = choose(scores)
    return Selection(scores, chosen, k), fits[chosen]


def select_or_test(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    used: list[int],
    u: Unknowns,
    base: list[Candidate],
    fk_choices: list[bool],
    jac_all: dict[int, Array] | None,
    fixed_scale: float,
    max_iterations: int | None = None,
) -> tuple[Selection | None, Candidate, Fit, float | None]:
    """(selection or None, chosen model, its fit, F statistic of the FK test or None)."""
    data = chain_data([obs[i] for i in used], [B[i] for i in used])
    jac = None if jac_all is None else np.stack([jac_all[i] for i in used])
    if len(used) >= MIN_FRAMES and (len(base) > 1 or len(fk_choices) > 1):
        selection, fitted = select(
            data, u, base, fk_choices, jac, fixed_scale=fixed_scale, max_iterations=max_iterations
        )
        return selection, selection.chosen, fitted, fk_excess_statistic(fitted.refined, [obs[i] for i in used])
    # too few frames to compare models by folds: the first allowed model, FK errors by an F test
    c = next((b for b in base if b.intrinsics != GIVEN or len(base) == 1), base[0])
    if len(fk_choices) == 1 and fk_choices[0]:
        c = Candidate(True, c.intrinsics, c.free_scale)
    fitted = fit(data, u, c, jac if c.fk_errors else None, fixed_scale, max_iterations)
    fk_F = fk_excess_statistic(fitted.refined, [obs[i] for i in used])
    from scipy import special  # here only: scipy.special costs ~0.3 s of start-up, the k-fold path needs none

    if (
        not c.fk_errors
        and len(fk_choices) > 1
        and fk_F > special.fdtri(*fk_F_dofs(fitted.refined, len(used)), 1.0 - FK_TEST_ALPHA)
    ):
        c = Candidate(True, c.intrinsics, c.free_scale)
        fitted = fit(data, fitted.refined.unknowns, c, jac, fixed_scale, max_iterations)
    return None, c, fitted, fk_F
