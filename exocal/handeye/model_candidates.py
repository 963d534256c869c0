"""The candidate solve models of the model selection (:mod:`exocal.handeye.model_selection`), their
held-out scores, and the choice among them: the simplest within ``TIE_TOLERANCE`` of the best."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from exocal.errors import SolveError
from exocal.geometry.se3 import Array
from exocal.vision import intrinsics

if TYPE_CHECKING:
    from exocal.handeye.chain_model import Unknowns
    from exocal.handeye.fk_smooth import OffsetTest
    from exocal.handeye.model_blend import Blend

#: A simpler model is chosen when its held-out RMS is within this fraction of the best.
TIE_TOLERANCE = 0.02
#: Intrinsics choice meaning "keep the given K and distortion fixed".
GIVEN = "given"


@dataclass(frozen=True)
class Candidate:
    fk_errors: bool
    intrinsics: str  # GIVEN, or the distortion model of refined intrinsics (intrinsics.DIST_MODELS)
    free_scale: bool
    #: FK-error model only: the deviations' prior in joint space (``sigma_q^2 J_i J_i^T``: needs the recorded
    #: joints and the robot's model) instead of per hand-pose axis (``fk_errors.refine_with_fk_errors``)
    joint_prior: bool = False

    def __post_init__(self) -> None:
        if self.joint_prior and not self.fk_errors:
            raise ValueError("internal: a joint-space prior belongs to the FK-error model only")

    @property
    def uses_joints(self) -> bool:
        """Its fits take the frames' motion Jacobians in the joints."""
        return self.fk_errors and self.joint_prior

    @property
    def free_intrinsics(self) -> tuple[int, ...]:
        if self.intrinsics == GIVEN:
            return ()
        return (0, 1, 2, 3, *(4 + k for k in intrinsics.DIST_MODELS[self.intrinsics]))

    @property
    def n_global_params(self) -> int:
        return 12 + len(self.free_intrinsics) + int(self.free_scale)

    @property
    def label(self) -> str:
        robot = (
            ("per-pose FK errors" + (" in joint space" if self.joint_prior else ""))
            if self.fk_errors
            else "rigid chain"
        )
        intr = "given K fixed" if self.intrinsics == GIVEN else f"K refined ({self.intrinsics} distortion)"
        scale = "scale free" if self.free_scale else "scale fixed"
        return f"{robot}, {intr}, {scale}"


@dataclass(frozen=True)
class CandidateScore:
    candidate: Candidate
    heldout_rms_px: float  # inf when a fold fit failed
    in_sample_rms_px: float  # the fitted model's own residual (FK-error model: with the per-pose deviations)
    heldout_frame_rms_px: Array  # (F,) each frame's RMS when it was held out (frames in fit order)
    in_sample_chain_rms_px: float | None = None  # rigid-chain prediction with the fitted globals (None: as above)
    #: each fold fit: (the frame numbers it held out, its solution), in fold order (empty: a fold failed)
    fold_fits: tuple[tuple[np.ndarray, Unknowns], ...] = ()


@dataclass(frozen=True)
class Selection:
    scores: list[CandidateScore]  # every candidate tried, in the order tried
    chosen: Candidate
    n_folds: int
    blend: Blend | None = None  # the result blends ``chosen`` with its other robot model (model_blend)
    #: with the joints known: is a common joint offset in the FK-error fit's deviations (exocal.handeye.fk_smooth)
    fk_offset_test: OffsetTest | None = None
    #: FK errors evident but random per pose: the choice was among the FK-error candidates only, no blend
    rigid_left_out: bool = False

    @property
    def heldout_rms_px(self) -> float:
        """The result's held-out RMS [px]: the blend's, else the chosen model's."""
        return self.blend.heldout_rms_px if self.blend is not None else self.chosen_score.heldout_rms_px

    def score_of(self, c: Candidate) -> CandidateScore | None:
        return next((s for s in self.scores if s.candidate == c), None)

    @property
    def chosen_score(self) -> CandidateScore:
        s = self.score_of(self.chosen)
        if s is None:
            raise SolveError("internal: the chosen model has no score")
        return s


def candidates(
    has_K: bool,
    fix_intrinsics: bool | None,
    dist_model: str | None,
    fk_errors: bool | None,
    free_scale: bool | None,
) -> tuple[list[Candidate], list[bool]]:
    """(rigid candidates, FK choices) allowed by the forced options (None: choose)."""
    if fix_intrinsics is True:
        intr = [GIVEN]
    else:
        refined = [dist_model] if dist_model is not None else ["k1k2", "full"]
        intr = ([GIVEN] if has_K and fix_intrinsics is None else []) + refined
    scales = [True, False] if free_scale is None else [free_scale]
    fks = [False, True] if fk_errors is None else [fk_errors]
    base = [Candidate(False, i, s) for i in intr for s in scales]
    return base, fks


#: The FK-error model's deviation priors (``Candidate.joint_prior``) by name, as SolveOptions.fk_prior takes them.
FK_PRIORS = {"joints": True, "hand_pose": False}


def fk_priors(fk_prior: str | None, with_joints: bool) -> tuple[bool, ...]:
    """The ``joint_prior`` values to try: the forced one, else with the joints known both (the joint-space prior
    first, then the per-hand-pose-axis one), else the per-axis one. Which predicts better depends on the robot's
    errors (measured, docs/benchmarks.md stop 16: i.i.d. joint noise favours the joint-space prior, constant joint
    offsets the per-axis one), so both are scored."""
    if fk_prior is not None:
        if fk_prior not in FK_PRIORS:
            raise SolveError(f"unknown FK prior {fk_prior!r}: expected one of {', '.join(FK_PRIORS)}")
        if FK_PRIORS[fk_prior] and not with_joints:
            raise SolveError(
                "the FK prior 'joints' needs every used frame's joint_positions and a known robot model "
                "(capture.json robot.model or a robot description); use the hand-pose prior"
            )
        return (FK_PRIORS[fk_prior],)
    return (True, False) if with_joints else (False,)


def fk_variants(c: Candidate, priors: Sequence[bool]) -> list[Candidate]:
    """The FK-error candidates of rigid candidate ``c`` (same intrinsics and scale choice), one per prior."""
    return [Candidate(True, c.intrinsics, c.free_scale, p) for p in priors]


def joint_jacobians(c: Candidate, motion_jacobians: Array | None) -> Array | None:
    """The motion Jacobians (F, 6, n_joints) a candidate's FK-error fit takes: with the joint-space prior they are
    required, else (rigid chain, per-axis prior) none, so callers may pass them for every candidate."""
    if not c.uses_joints:
        return None
    if motion_jacobians is None:
        raise SolveError(f"internal: {c.label} needs the frames' motion Jacobians in the joints")
    return motion_jacobians


def choose(scores: Sequence[CandidateScore]) -> Candidate:
    """The simplest candidate within TIE_TOLERANCE of the best held-out RMS."""
    finite = [s for s in scores if np.isfinite(s.heldout_rms_px)]
    if not finite:
        return scores[0].candidate
    best = min(s.heldout_rms_px for s in finite)
    near = [s for s in finite if s.heldout_rms_px <= best * (1.0 + TIE_TOLERANCE)]
    return min(
        near, key=lambda s: (int(s.candidate.fk_errors), s.candidate.n_global_params, s.heldout_rms_px)
    ).candidate
