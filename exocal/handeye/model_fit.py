"""Fitting one candidate solve model on all frames, or a blend of the rigid-chain and FK-error fits.

:func:`fit` is what :mod:`exocal.handeye.model_selection` runs for each candidate (warm-started, linear loss);
:func:`blended` makes a blend from two such fits (:mod:`exocal.handeye.model_blend`); :func:`refit` fits either
again on other frames (the pipeline's final outlier check), keeping a blend's weight.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from exocal.errors import SolveError
from exocal.geometry.se3 import Array
from exocal.handeye import model_blend
from exocal.handeye.chain import ChainData, RefineResult, Unknowns, refine
from exocal.handeye.fk_errors import FKRefineResult, refine_with_fk_errors
from exocal.handeye.model_candidates import GIVEN, Candidate, joint_jacobians
from exocal.vision import intrinsics


@dataclass(frozen=True)
class Fit:
    refined: RefineResult
    fk: FKRefineResult | None
    blend_of: tuple[Fit, Fit, float] | None = None  # a blend: (rigid fit, FK-error fit, FK weight)
    candidate: Candidate | None = None  # the model fitted (a blend: None; its two fits name theirs)


def blended(data: ChainData, rigid: Fit, fk: Fit, w: float) -> Fit:
    """The blend of two all-frames fits at FK weight ``w`` (:mod:`exocal.handeye.model_blend`)."""
    if fk.fk is None:
        raise SolveError("internal: a blend needs the FK-error fit second")
    refined, fk_result = model_blend.blend_fits(data, rigid.refined, fk.fk, w)
    return Fit(refined, fk_result, (rigid, fk, w))


def refit(
    data: ChainData,
    fitted: Fit,
    c: Candidate,
    motion_jacobians: Array | None = None,
    fixed_scale: float = 1.0,
    max_iterations: int | None = None,
) -> Fit:
    """:func:`fit` again on ``data`` (other frames) from ``fitted``'s solution; a blend refits both its fits (each
    as the model it was: ``c`` is the chosen candidate, the blend's two fits carry theirs)."""
    if fitted.blend_of is None:
        return fit(data, fitted.refined.unknowns, c, motion_jacobians, fixed_scale, max_iterations)
    r, f, w = fitted.blend_of
    rc = r.candidate or dataclasses.replace(c, fk_errors=False, joint_prior=False)
    fc = f.candidate or dataclasses.replace(c, fk_errors=True)
    r2 = fit(data, r.refined.unknowns, rc, None, fixed_scale, max_iterations)
    f2 = fit(data, f.refined.unknowns, fc, motion_jacobians, fixed_scale, max_iterations)
    return blended(data, r2, f2, w)


def fit(
    data: ChainData,
    u0: Unknowns,
    c: Candidate,
    motion_jacobians: Array | None = None,
    fixed_scale: float = 1.0,
    max_iterations: int | None = None,
) -> Fit:
    """Fit one candidate from ``u0`` (linear loss); a fixed-scale candidate uses ``fixed_scale``.

    ``motion_jacobians`` (F, 6, n_joints) are used by a candidate with the joint-space FK prior only (required
    there), so the caller may pass them for every candidate."""
    u0 = _with_intrinsics_model(u0, c)
    if not c.free_scale:
        u0 = Unknowns(u0.T_cam_in_mount, u0.T_board_in_mount, u0.intrinsics, fixed_scale)
    cap: dict[str, Any] = {} if max_iterations is None else {"max_iterations": max_iterations}
    rigid = refine(data, u0, c.free_intrinsics, c.free_scale, loss="linear", **cap)
    if not c.fk_errors:
        return Fit(rigid, None, candidate=c)
    fk = refine_with_fk_errors(
        data,
        rigid.unknowns,
        c.free_intrinsics,
        c.free_scale,
        motion_jacobians=joint_jacobians(c, motion_jacobians),
        **cap,
    )
    return Fit(fk.refined, fk, candidate=c)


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
