"""A blend of the rigid-chain and the per-pose FK-error fits, weighted by held-out prediction (stacking).

On a real robot the two robot models err in opposite ways. The rigid chain's globals (intrinsics, camera
pose) soak up the part of the robot's FK error that is smooth over the captured poses: that predicts
nearby poses well and far ones badly. The FK-error model keeps the globals clean but predicts every new
pose as if the robot were exact. Their parameter average predicts new poses better than either (real
ABB capture, 4-fold held-out: 1.31 px at half weight vs 1.46 / 1.39 px; see docs/benchmarks.md).

The weight ``w`` of the FK-error fit is chosen, like the model, by the k-fold held-out RMS: each fold's
two fits (the same folds, already fitted for the candidates' scores) are blended and predict the frames
that fold left out, so trying a weight costs a prediction, not a fit. The blend replaces the chosen
model when it predicts better. Blended parameters: each pose moves from the rigid fit's toward the FK fit's
by ``w`` (rotation along the geodesic, translation on the line), the intrinsics and print scale by ``w``,
and each frame's FK deviation is the FK fit's times ``w``. The covariance is the two fits' weighted average:
the blend's error is the weighted sum of the two fits' (correlated) errors, whose covariance that average bounds
from above. As for a single model, it is the sampling uncertainty of the result: the two models' disagreement is
not added (on the ABB capture it would add little: camera rotation sigma 0.35 -> 0.41 deg, verify's 3D limit
9.29 -> 9.4 mm).

A blend is only made where the data show robot FK errors (the F test of
:func:`exocal.handeye.fk_errors.fk_excess_statistic`, see :func:`exocal.handeye.model_selection.select`): with an
accurate robot the rigid chain is right and a blend would win on noise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, RefineResult, Unknowns
from exocal.handeye.fk_errors import FKRefineResult
from exocal.handeye.heldout import pool, predict_rms
from exocal.handeye.model_candidates import Candidate, CandidateScore

#: FK-error weights tried between the two pure models (0: the rigid fit, 1: the FK-error fit).
WEIGHTS = (0.25, 0.5, 0.75)
#: The blend replaces the chosen model when its held-out RMS is below the chosen one's by more than this fraction.
MARGIN = 0.0


@dataclass(frozen=True)
class Blend:
    """The chosen blend: the two candidates (same intrinsics and print-scale choice), the FK-error fit's weight
    and the blend's held-out score, with every weight tried (the pure models' ends included)."""

    rigid: Candidate
    fk: Candidate
    fk_weight: float
    heldout_rms_px: float
    heldout_frame_rms_px: Array  # (F,) each frame's RMS when it was held out
    tried: tuple[tuple[float, float], ...]  # (FK weight, held-out RMS [px]) in weight order


def label(b: Blend) -> str:
    """The blend in words, like :attr:`Candidate.label`."""
    fk = "per-pose FK errors" + (" in joint space" if b.fk.joint_prior else "")
    return f"rigid chain and {fk} blended at FK weight {b.fk_weight:.2f}, " + b.rigid.label.split(", ", 1)[1]


def blend_unknowns(u_rigid: Unknowns, u_fk: Unknowns, w: float) -> Unknowns:
    """The parameters ``w`` of the way from the rigid fit's to the FK-error fit's."""
    return Unknowns(
        _blend_pose(u_rigid.T_cam_in_mount, u_fk.T_cam_in_mount, w),
        _blend_pose(u_rigid.T_board_in_mount, u_fk.T_board_in_mount, w),
        (1.0 - w) * u_rigid.intrinsics + w * u_fk.intrinsics,
        (1.0 - w) * u_rigid.board_scale + w * u_fk.board_scale,
    )


def _blend_pose(T_a: Array, T_b: Array, w: float) -> Array:
    R = T_a[:3, :3] @ se3.rotvec_to_R(w * se3.R_to_rotvec(T_a[:3, :3].T @ T_b[:3, :3]))
    return se3.make_T(R, (1.0 - w) * T_a[:3, 3] + w * T_b[:3, 3])


def blend_score(data: ChainData, rigid: CandidateScore, fk: CandidateScore, w: float) -> tuple[float, Array]:
    """(pooled held-out RMS [px], (F,) per-frame held-out RMS) of the blend at FK weight ``w``: each fold's two
    fits blended, predicting the frames that fold left out (the candidates' own folds and fold fits)."""
    scored = []
    for (test, u_r), (_, u_f) in zip(rigid.fold_fits, fk.fold_fits, strict=True):
        _, rms_f, n_f = predict_rms(data.subset(test), blend_unknowns(u_r, u_f, w))
        scored.append((test, rms_f, n_f))
    return pool(data.n_frames, scored)


def score_blends(data: ChainData, rigid: CandidateScore, fk: CandidateScore) -> Blend | None:
    """The best-predicting weight (ends included) from the two candidates' fold fits (None: a candidate has no
    fold fits, or they held out other frames)."""
    a, b = rigid.fold_fits, fk.fold_fits
    if not a or len(a) != len(b) or any(not np.array_equal(x[0], y[0]) for x, y in zip(a, b, strict=True)):
        return None
    tried = [(0.0, rigid.heldout_rms_px, rigid.heldout_frame_rms_px)]
    tried += [(w, *blend_score(data, rigid, fk, w)) for w in WEIGHTS]
    tried.append((1.0, fk.heldout_rms_px, fk.heldout_frame_rms_px))
    w, rms, frame_rms = min(tried, key=lambda t: t[1])
    return Blend(rigid.candidate, fk.candidate, w, rms, frame_rms, tuple((t[0], t[1]) for t in tried))


def best_blend(data: ChainData, scores: Sequence[CandidateScore], chosen: Candidate) -> Blend | None:
    """The best-predicting blend of a rigid-chain candidate and an FK-error one of the same intrinsics and print
    scale, when it predicts the held-out frames better than ``chosen`` alone and than every scored model of those
    pairs on its own (None: no such pair was scored, or a pure model predicts best). ``chosen``'s own pair is one
    of them; the others matter where the tie rule chose a simpler model than the one the FK-error model was
    fitted on (e.g. scale fixed, its FK-error fit scale free)."""
    by = {s.candidate: s for s in scores if np.isfinite(s.heldout_rms_px)}
    if chosen not in by:
        return None
    found: list[Blend] = []  # each pair's best weight, the pure ends (0, 1) included
    for f in (s for k, s in by.items() if k.fk_errors):
        r = by.get(dataclasses.replace(f.candidate, fk_errors=False, joint_prior=False))
        b = None if r is None else score_blends(data, r, f)
        if b is not None:
            found.append(b)
    if not found:
        return None
    b = min(found, key=lambda b: b.heldout_rms_px)
    if b.fk_weight in (0.0, 1.0) or b.heldout_rms_px >= (1.0 - MARGIN) * by[chosen].heldout_rms_px:
        return None
    return b


def end_of(b: Blend, scores: Sequence[CandidateScore], chosen: Candidate) -> Candidate:
    """The candidate the blend stands for: ``chosen`` when it is one of the blend's two, else the one of them
    that predicts better (the blend's intrinsics and print scale, which ``chosen`` then does not have)."""
    if chosen in (b.rigid, b.fk):
        return chosen
    held = {s.candidate: s.heldout_rms_px for s in scores}
    return min((b.rigid, b.fk), key=lambda c: held.get(c, np.inf))


def blend_fits(
    data: ChainData, rigid: RefineResult, fk: FKRefineResult, w: float
) -> tuple[RefineResult, FKRefineResult]:
    """(rigid-chain result, FK-error result) of the blend of two all-frames fits (same free parameters)."""
    u = blend_unknowns(rigid.unknowns, fk.refined.unknowns, w)
    m = ChainModel(data, u, (), False)
    a, b = rigid, fk.refined
    static = None
    if a.cov_params_static is not None and b.cov_params_static is not None:
        static = _mix(a.cov_params_static, b.cov_params_static, w)
    r = m.residuals(m.x0())
    sq = np.sum(r.reshape(-1, 2) ** 2, axis=1)
    n_f = np.maximum(np.bincount(data.frame_index, minlength=data.n_frames), 1)
    refined = RefineResult(
        unknowns=u,
        residuals_px=r.reshape(-1, 2),
        frame_rms_px=np.sqrt(np.bincount(data.frame_index, sq, data.n_frames) / n_f),
        rms_px=float(np.sqrt(sq.mean())),
        param_names=a.param_names,
        cov_params=_mix(a.cov_params, b.cov_params, w),
        cov_params_independent=_mix(a.cov_params_independent, b.cov_params_independent, w),
        cov_cam_in_mount=_mix(a.cov_cam_in_mount, b.cov_cam_in_mount, w),
        cov_board_in_mount=_mix(a.cov_board_in_mount, b.cov_board_in_mount, w),
        sigma2_px2=(1.0 - w) * a.sigma2_px2 + w * b.sigma2_px2,
        n_evaluations=a.n_evaluations + b.n_evaluations,
        converged=a.converged and b.converged,
        iterations=a.iterations + b.iterations,
        initial_cost_per_obs=b.initial_cost_per_obs,
        final_cost_per_obs=b.final_cost_per_obs,
        warnings=tuple(dict.fromkeys(a.warnings + b.warnings)),
        cov_params_static=static,
    )
    # the fitted model itself: each frame's FK deviation at w times the FK-error fit's
    rms_c, frame_rms_c, _ = predict_rms(dataclasses.replace(data, B=data.B @ se3.exp6(w * fk.deviations)), u)
    blended_fk = dataclasses.replace(
        fk,
        refined=refined,
        deviations=w * fk.deviations,
        deviation_pos_mm=w * fk.deviation_pos_mm,
        deviation_rot_deg=w * fk.deviation_rot_deg,
        corrected_rms_px=rms_c,
        corrected_frame_rms_px=frame_rms_c,
    )
    return refined, blended_fk


def _mix(cov_a: Array, cov_b: Array, w: float) -> Array:
    """The weighted average of two covariances: it bounds the covariance of ``(1 - w) a + w b`` from above."""
    return np.asarray((1.0 - w) * cov_a + w * cov_b, dtype=np.float64)
