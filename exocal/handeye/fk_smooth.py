"""Are the robot's FK errors smooth in the joints (a common joint offset) or random per pose?

The two robot models of the selection (:mod:`exocal.handeye.model_selection`) differ in what they do with
robot FK errors. The rigid chain's globals soak up the part that is smooth over the captured poses, which
predicts nearby poses: the reason a blend of the two fits can beat either on a real arm. Errors that are
random per pose (joint reading noise, backlash) have no such part: the rigid chain's globals then take up
noise, and although held-out pixels cannot always tell (the held-out frames carry their own FK noise, and
a model may win its folds by a few percent on that noise), its camera pose is worse. Measured on the
simulated Panda with i.i.d. joint noise of 2e-4 rad (docs/benchmarks.md, stop 17): blends of the rigid
and FK-error fits won their folds by 3.1 % and 3.7 % and put the camera 0.41-0.85 mm off, where the
FK-error model alone was 0.15 mm off.

The test, with the recorded joints and the robot model: the FK-error fit's per-pose deviations ``d_i``
(its joint-space prior, ``d_i ~ N(0, sigma_q^2 J_i J_i^T)`` under random joint errors) are regressed on a
common joint offset, ``d_i = J_i dq``, by generalised least squares in the prior's metric. Under random
errors the offset explains a chi-square share of ``rank`` dofs, so ``F = (explained / rank) / (rest / d2)``
with ``d2 = sum_i rank(J_i) - rank`` (6 per pose with 6 or more joints) follows F(rank, d2) roughly (the
deviations are shrunk estimates and the globals absorb a part of them: both numerator and denominator
alike). Measured there: F <= 1.15 in 5 draws of i.i.d. joint noise, 3.4-22.3 in 4 draws of constant joint
offsets of 5e-4 rad (plus 3e-5 rad noise).

The rule acts only where the FK-error models predict nearly as well as the rigid chain (:func:`fk_near_rigid`):
the F test that calls FK errors evident also fires on detection glitches, and then the rigid chain predicts the
held-out frames clearly better.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from exocal.geometry.se3 import Array
from exocal.handeye.fk_errors import f_quantile

if TYPE_CHECKING:
    from exocal.handeye.model_candidates import CandidateScore

#: Significance level of the test: below it the FK errors count as smooth (the rigid chain and blends stay in
#: the choice). A lenient level, as missing a smooth error costs more than calling random errors smooth (which
#: is the selection as without the test). Measured in the model selection's inner fits (15 frames, F(7, 83):
#: 0.99 / 0.95 quantiles 2.86 / 2.12) of the 4 offsets draws: 1.89-20.6; at 0.01, 3 of those 16 fits called
#: random, offsets bench 1.058, 1.039, 0.977, 1.030; at 0.05, 1 of 16 and 1.058, 1.028, 1.022, 1.030, as without it.
ALPHA = 0.05
#: The rule on random FK errors (the selection's choice among the FK-error candidates only) applies only where the
#: best FK-error candidate's held-out RMS is within this fraction above the best rigid one's: the rule overrides a
#: held-out gain of a few percent, not a clear one. Measured (docs/benchmarks.md, stop 18): 0.66-1.10x in the 30
#: joint-noise honest-sigma trials; 1.84x in an exact-FK trial whose F test fired on detection glitches (5 markers
#: dropped), where the rule put the camera 0.099 mm off and the rigid chain is 0.008 mm off.
RANDOM_FK_TOLERANCE = 0.25
#: Relative rank tolerance of each pose's ``J_i J_i^T`` and of the offsets' normal matrix.
RANK_TOL = 1e-8


@dataclass(frozen=True)
class OffsetTest:
    """The common-joint-offset regression of the FK-error fit's deviations."""

    statistic: float  # F statistic (see the module doc)
    dof: tuple[int, int]  # (rank of the offsets, sum_i rank(J_i) - rank)
    explained: float  # share of the deviations' prior-metric sum of squares the common offset explains
    offset_rad: Array  # (n_joints,) the fitted common offset [rad] (in the directions the poses resolve)

    @property
    def smooth(self) -> bool:
        """A common joint offset explains more of the deviations than random joint errors would (at ALPHA)."""
        return bool(self.statistic > f_quantile(*self.dof, 1.0 - ALPHA))


def offset_test(deviations: Array, motion_jacobians: Array) -> OffsetTest | None:
    """:class:`OffsetTest` of ``deviations`` (F, 6) [rot rad, pos m] with ``motion_jacobians`` (F, 6, n_joints)
    (None: too few frames or no resolvable offset)."""
    d = np.asarray(deviations, dtype=np.float64)
    J = np.asarray(motion_jacobians, dtype=np.float64)
    G = np.einsum("fik,fjk->fij", J, J)
    # the prior's metric on the deviations each pose's joints can make (rank min(6, n_joints)): a robot with
    # fewer than 6 joints has no deviation out of that range (the fit's prior pins it), and no dof there
    W = np.linalg.pinv(G, rcond=RANK_TOL, hermitian=True)  # (F, 6, 6)
    A = np.einsum("fki,fkl,flj->ij", J, W, J)  # sum J^T W J
    if not np.all(np.isfinite(A)) or not np.any(A):
        return None
    rank = int(np.linalg.matrix_rank(A, tol=RANK_TOL * float(np.abs(A).max())))
    dof2 = int(sum(np.linalg.matrix_rank(Ji, tol=RANK_TOL * max(float(np.abs(Ji).max()), 1e-300)) for Ji in J)) - rank
    if rank == 0 or dof2 <= 0:
        return None
    dq = np.linalg.pinv(A, rcond=RANK_TOL) @ np.einsum("fki,fkl,fl->i", J, W, d)
    r = d - np.einsum("fij,j->fi", J, dq)
    ss0 = float(np.einsum("fi,fij,fj->", d, W, d))
    ss1 = float(np.einsum("fi,fij,fj->", r, W, r))
    if ss0 <= 0.0 or ss1 <= 0.0:
        return None
    stat = ((ss0 - ss1) / rank) / (ss1 / dof2)
    return OffsetTest(float(stat), (rank, dof2), 1.0 - ss1 / ss0, np.asarray(dq, dtype=np.float64))


def fk_near_rigid(scores: Sequence[CandidateScore]) -> bool:
    """The best FK-error candidate's held-out RMS is within RANDOM_FK_TOLERANCE above the best rigid one's (both
    scored, finite): where the rule on random FK errors may apply."""
    fk = [s.heldout_rms_px for s in scores if s.candidate.fk_errors and np.isfinite(s.heldout_rms_px)]
    rigid = [s.heldout_rms_px for s in scores if not s.candidate.fk_errors and np.isfinite(s.heldout_rms_px)]
    return bool(fk and rigid and min(fk) <= (1.0 + RANDOM_FK_TOLERANCE) * min(rigid))
