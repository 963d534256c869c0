"""Choose the solve model by held-out prediction: k-fold over the frames, warm-started fits.

A candidate model is a choice of: rigid robot chain or per-pose FK errors
(:mod:`exocal.handeye.fk_errors`); the given intrinsics fixed or refined with a
distortion model; the board print scale free or fixed. Each candidate is fitted
on all frames, then on each of ``k`` folds' training frames (starting from the
all-frames solution, so a fold costs a few iterations), and scored by the RMS
[px] of the rigid-chain prediction of the frames it did not see: what a user
predicts at run time from the robot's FK. The chosen model is the simplest
(fewest parameters) whose held-out RMS is within ``TIE_TOLERANCE`` of the best
(:mod:`exocal.handeye.model_candidates`: the candidates, their scores and the choice). When a blend of a
rigid-chain and an FK-error fit of the same intrinsics and print scale predicts the held-out frames better
still, that blend is the result and the chosen model is the better of its two
(:mod:`exocal.handeye.model_blend`: scored from the same fold fits, at no extra fit). With the recorded
joints of a known robot, FK errors that are in evidence but that no common joint offset explains (random per
pose, :mod:`exocal.handeye.fk_smooth`) leave the rigid chain and blends out: the choice is then among the
FK-error candidates, unless the best of them predicts more than ``fk_smooth.RANDOM_FK_TOLERANCE`` worse than the
best rigid one.
A candidate's in-sample RMS is its own fitted model's residual (the FK-error model: every corner
with its frame's estimated deviation); the rigid-chain residual of the same fit is kept beside it.

Search (greedy, each fit warm-started from the previous one): every intrinsics choice
with the first scale choice; the other scale choices for the best of them; then the
FK-error model on the best ``FK_SHORTLIST`` rigid candidates (those fits cost the most; with the recorded joints
and the robot's model, with each of its two priors where the F test shows FK errors, else the joint-space one:
:func:`exocal.handeye.model_candidates.fk_priors`). Its start,
the best rigid fit, is known once the first scale choice is scored: with a forked child, that FK-error fit
runs there while the other scale choices are tried, and is used if its rigid candidate stays the best.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.fork_pool import ForkPool
from exocal.geometry.se3 import Array
from exocal.handeye import model_blend
from exocal.handeye.chain import ChainData, RefineResult, Unknowns
from exocal.handeye.fk_errors import f_quantile, fk_excess_statistic, fk_F_dofs
from exocal.handeye.fk_smooth import OffsetTest, fk_near_rigid, offset_test
from exocal.handeye.heldout import FOLDS, FoldFit, fold_work, folds, heldout, pooled
from exocal.handeye.model_candidates import (
    GIVEN,
    Candidate,
    CandidateScore,
    Selection,
    choose,
    fk_variants,
)
from exocal.handeye.model_candidates import fk_priors as default_fk_priors
from exocal.handeye.model_fit import Fit, blended, fit
from exocal.handeye.observations import chain_data
from exocal.vision.detect import BoardObservation

#: Fewer usable frames than this: no selection (the fold fits would be too weak to compare models).
MIN_FRAMES = 8
#: The FK-error model is tried on this many of the best rigid candidates.
FK_SHORTLIST = 1
#: Significance level of the test for robot FK errors: when there are too few frames for folds, and before a
#: blend of the rigid and FK-error fits replaces the chosen model.
FK_TEST_ALPHA = 1e-3


def select(
    data: ChainData,
    u0: Unknowns,
    base: Sequence[Candidate],
    fk_choices: Sequence[bool],
    motion_jacobians: Array | None = None,
    k: int = FOLDS,
    fixed_scale: float = 1.0,
    max_iterations: int | None = None,
    parallel: bool = True,
    fk_evident: Callable[[RefineResult], bool] | None = None,
    fk_priors: Sequence[bool] | None = None,
) -> tuple[Selection, Fit]:
    """Fit and score the candidates by ``k``-fold held-out RMS; (selection, all-frames fit of the chosen one).

    ``parallel``: the fold fits run in a :class:`~exocal.estimation.fork_pool.ForkPool` (a forked second
    process, where it can) while this one goes on with the next candidate's all-frames fit, and so does the
    all-frames fit of the FK-error model on the best rigid candidate so far while the other scale choices are
    tried (used only when that candidate stays the best; else dropped unasked, so without a child it never
    runs); the results are the serial ones, bit for bit (False: every fit here, as it is reached).

    ``fk_evident``: given the rigid fit of a winning blend, whether the data show robot FK errors at all (None:
    assumed). Without them the rigid chain is right and a blend's gain is noise: no blend.

    ``fk_priors``: the FK-error model's priors to try (``Candidate.joint_prior`` values; None: both when
    ``motion_jacobians`` are given, else the per-axis one; :func:`exocal.handeye.model_candidates.fk_priors`)."""
    evident = _assumed if fk_evident is None else fk_evident
    work = functools.partial(_pool_work, data, motion_jacobians, fixed_scale, max_iterations)
    with ForkPool(work) as pool:
        priors = tuple(fk_priors) if fk_priors is not None else default_fk_priors(None, motion_jacobians is not None)
        sel, fitted, fits = _select(
            data,
            u0,
            base,
            fk_choices,
            motion_jacobians,
            k,
            fixed_scale,
            max_iterations,
            pool,
            parallel,
            priors,
            evident,
        )
    test = _offset_test(sel, fits, motion_jacobians)
    sel = dataclasses.replace(sel, fk_offset_test=test)
    # fk_near_rigid: both robot models scored (finite), the FK-error ones within RANDOM_FK_TOLERANCE of the rigid
    if test is not None and not test.smooth and fk_near_rigid(sel.scores) and _fk_evident(sel, fits, evident):
        # FK errors there but random per pose: what the rigid chain's globals would soak up is noise
        chosen = choose([s for s in sel.scores if s.candidate.fk_errors and np.isfinite(s.heldout_rms_px)])
        return dataclasses.replace(sel, chosen=chosen, rigid_left_out=True), fits[chosen]
    blend = model_blend.best_blend(data, sel.scores, sel.chosen)
    if blend is None or not evident(fits[blend.rigid].refined):
        return sel, fitted
    chosen = model_blend.end_of(blend, sel.scores, sel.chosen)
    return dataclasses.replace(sel, chosen=chosen, blend=blend), blended(
        data, fits[blend.rigid], fits[blend.fk], blend.fk_weight
    )


def _offset_test(sel: Selection, fits: dict[Candidate, Fit], motion_jacobians: Array | None) -> OffsetTest | None:
    """The common-joint-offset test (:mod:`exocal.handeye.fk_smooth`) of the best-predicting FK-error fit with the
    joint-space prior (None: no such fit, e.g. without the joints, or no test possible)."""
    if motion_jacobians is None:
        return None
    joint = [s for s in sel.scores if s.candidate.uses_joints and s.candidate in fits]
    if not joint:
        return None
    best = min(joint, key=lambda s: s.heldout_rms_px)
    fk = fits[best.candidate].fk
    return None if fk is None else offset_test(fk.deviations, motion_jacobians)


def _assumed(_rigid: RefineResult) -> bool:
    """``select``'s ``fk_evident`` when none is given: robot FK errors are assumed."""
    return True


def _fk_evident(sel: Selection, fits: dict[Candidate, Fit], fk_evident: Callable[[RefineResult], bool]) -> bool:
    """Whether the data show robot FK errors (the F test on the best rigid fit; assumed without a rigid fit)."""
    rigid = [s for s in sel.scores if not s.candidate.fk_errors and s.candidate in fits]
    if not rigid:
        return True
    return fk_evident(fits[min(rigid, key=lambda s: s.heldout_rms_px).candidate].refined)


#: A task of the pool: ("fold", candidate, its all-frames solution, held-out frame numbers) or ("fit",
#: candidate, start, None): :func:`fit` of the candidate on all frames.
Task = tuple[str, Candidate, Unknowns, np.ndarray | None]


def _pool_work(
    data: ChainData, motion_jacobians: Array | None, fixed_scale: float, max_iterations: int | None, task: Task
) -> Any:
    kind, c, u, test = task
    if kind == "fit":
        return fit(data, u, c, motion_jacobians, fixed_scale, max_iterations)
    if test is None:
        raise ValueError(f"a fold task of {c.label} without its held-out frames")
    return fold_work(data, motion_jacobians, (c, u, test))


def _select(
    data: ChainData,
    u0: Unknowns,
    base: Sequence[Candidate],
    fk_choices: Sequence[bool],
    motion_jacobians: Array | None,
    k: int,
    fixed_scale: float,
    max_iterations: int | None,
    pool: ForkPool[Task, Any],
    parallel: bool,
    priors: tuple[bool, ...],
    fk_evident: Callable[[RefineResult], bool] = _assumed,
) -> tuple[Selection, Fit, dict[Candidate, Fit]]:
    scores: list[CandidateScore] = []
    fits: dict[Candidate, Fit] = {}
    pending: list[tuple[Candidate, Fit, list[int]]] = []  # fitted, fold fits in the pool (in the order tried)
    error: SolveError | None = None

    def run(c: Candidate, start: Unknowns, ahead: int | None = None) -> None:
        """Fit ``c`` from ``start`` (``ahead``: the pool's ticket of that very fit) and queue its folds."""
        nonlocal error
        jac = motion_jacobians  # fit / heldout give them to a joint-space prior only
        try:
            f = fit(data, start, c, jac, fixed_scale, max_iterations) if ahead is None else pool.result(ahead)
        except (SolveError, np.linalg.LinAlgError) as exc:
            error = exc if isinstance(exc, SolveError) else SolveError(f"{c.label}: the solve failed ({exc})")
            return
        fits[c] = f
        if parallel:
            tickets = [pool.submit(("fold", c, f.refined.unknowns, test)) for test in folds(data.n_frames, k)]
            pending.append((c, f, tickets))
        else:
            us: list[FoldFit] = []
            add_score(c, f, heldout(data, f.refined.unknowns, c, k, jac, us), us)

    def add_score(c: Candidate, f: Fit, held: tuple[float, Array], us: list[FoldFit]) -> None:
        own = f.refined.rms_px if f.fk is None else f.fk.corrected_rms_px
        scores.append(CandidateScore(c, held[0], own, held[1], f.refined.rms_px, tuple(us)))

    def scored() -> list[CandidateScore]:
        """Every candidate's score so far (waiting for the pool's fold fits)."""
        for c, f, tickets in pending:
            us: list[FoldFit] = []
            add_score(c, f, pooled(data.n_frames, k, (pool.result(t) for t in tickets), us), us)
            pool.discard(tickets)  # those after a failed fold (the score is inf): not needed
        pending.clear()
        return scores

    def start_for(c: Candidate, prev: Candidate | None) -> Unknowns:
        u = fits[prev].refined.unknowns if prev in fits else u0
        if c.intrinsics != GIVEN:
            return u
        return Unknowns(u.T_cam_in_mount, u.T_board_in_mount, u0.intrinsics, u.board_scale)

    def best(among: Sequence[Candidate]) -> Candidate | None:
        ok = [s for s in scored() if s.candidate in among]
        return min(ok, key=lambda s: s.heldout_rms_px).candidate if ok else None

    # greedy: each intrinsics choice at the first scale choice, the other scale choices for the best of
    # them, then the FK-error model on the best rigid one
    rigid: list[Candidate] = []
    ahead: tuple[Candidate, int] | None = None  # an FK-error candidate's all-frames fit in the pool, ahead of its turn
    if False in fk_choices:
        first_scale = base[0].free_scale
        prev: Candidate | None = None
        for c in [b for b in base if b.free_scale == first_scale]:
            run(c, start_for(c, prev))
            prev = c if c in fits else prev
        top = best(base)
        if parallel and top is not None and True in fk_choices:  # the likely FK-error fit: from top's fit, now
            ahead_fc = fk_variants(top, priors)[0]
            ahead = (ahead_fc, pool.submit(("fit", ahead_fc, start_for(ahead_fc, top), None)))
        for c in [b for b in base if top is not None and b.intrinsics == top.intrinsics and b != top]:
            run(c, start_for(c, top))
        rigid = [s.candidate for s in sorted(scored(), key=lambda s: s.heldout_rms_px)]
    if True in fk_choices:
        for c in rigid[:FK_SHORTLIST] if rigid else list(base):
            tried = priors
            if len(priors) > 1 and c in fits and not fk_evident(fits[c].refined):
                tried = priors[:1]  # no FK errors in evidence: a second prior would only fit noise (and cost 5 fits)
            for fc in fk_variants(c, tried):
                if ahead is not None and ahead[0] == fc:  # fc == ahead_fc: c is top, the same start, that very fit
                    run(fc, start_for(fc, c), ahead[1])
                    ahead = None
                else:
                    run(fc, start_for(fc, c))
    if ahead is not None:  # another rigid candidate won meanwhile: that fit is not wanted
        pool.discard([ahead[1]])
    if not fits:
        raise error or SolveError("every candidate model failed to solve")
    chosen = choose(scored())
    return Selection(scores, chosen, k), fits[chosen], fits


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
    fk_priors: Sequence[bool] | None = None,
) -> tuple[Selection | None, Candidate, Fit, float | None]:
    """(selection or None, chosen model, its fit, F statistic of the FK test or None); ``fk_priors`` as in
    :func:`select` (the small-capture path uses the first)."""
    data = chain_data([obs[i] for i in used], [B[i] for i in used])
    jac = None if jac_all is None else np.stack([jac_all[i] for i in used])
    if len(used) >= MIN_FRAMES and (len(base) > 1 or len(fk_choices) > 1):
        used_obs = [obs[i] for i in used]
        verdicts: dict[int, tuple[RefineResult, bool]] = {}  # by fit: select asks of one fit up to three times

        def fk_evident(rigid: RefineResult) -> bool:
            """The F test of the rigid chain against free per-frame board poses rejects: FK errors are there."""
            if id(rigid) not in verdicts:  # the fit is kept with its verdict, so its id is not reused meanwhile
                F = fk_excess_statistic(rigid, used_obs)
                verdicts[id(rigid)] = (rigid, f_quantile(*fk_F_dofs(rigid, len(used)), 1.0 - FK_TEST_ALPHA) < F)
            return verdicts[id(rigid)][1]

        selection, fitted = select(
            data,
            u,
            base,
            fk_choices,
            jac,
            fixed_scale=fixed_scale,
            max_iterations=max_iterations,
            fk_evident=fk_evident,
            fk_priors=fk_priors,
        )
        return selection, selection.chosen, fitted, fk_excess_statistic(fitted.refined, [obs[i] for i in used])
    # too few frames to compare models by folds: the first allowed model, FK errors by an F test
    priors = tuple(fk_priors) if fk_priors is not None else default_fk_priors(None, jac is not None)
    c = next((b for b in base if b.intrinsics != GIVEN or len(base) == 1), base[0])
    if len(fk_choices) == 1 and fk_choices[0]:
        c = fk_variants(c, priors)[0]
    fitted = fit(data, u, c, jac, fixed_scale, max_iterations)
    fk_F = fk_excess_statistic(fitted.refined, [obs[i] for i in used])
    from scipy import special  # here only: scipy.special costs ~0.3 s of start-up, the k-fold path needs none

    if (
        not c.fk_errors
        and len(fk_choices) > 1
        and fk_F > special.fdtri(*fk_F_dofs(fitted.refined, len(used)), 1.0 - FK_TEST_ALPHA)
    ):
        c = fk_variants(c, priors)[0]
        fitted = fit(data, fitted.refined.unknowns, c, jac, fixed_scale, max_iterations)
    return None, c, fitted, fk_F
