"""Joint refinement that models robot FK errors: each frame's hand pose may deviate a little.

The rigid chain (:mod:`exocal.handeye.chain`) treats the robot's forward kinematics as
exact, so FK errors (encoder offsets, elasticity, model errors) leak into the
intrinsics and the camera pose. Here frame i's robot motion is ``B_i Exp(d_i)``
with a per-frame deviation ``d_i = [rot (3) rad, pos (3) m]`` and a Gaussian
prior ``d_i ~ N(0, diag(sigma_rot^2, sigma_pos^2))``. The prior's sigmas are
estimated from the data (EM on the variance components), so with an accurate
robot the deviations shrink to nothing and the result equals the rigid chain,
while with FK errors the per-frame board poses are freed as much as the data
says. The 6F deviations are eliminated per frame (Schur complement), so the
cost grows linearly with the number of frames.
"""

from __future__ import annotations

import dataclasses
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.lm import Damping, damped_search, small_decrease
from exocal.geometry import se3
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.projection import K_dist_from_vector
from exocal.geometry.se3 import Array
from exocal.handeye.chain import (
    ChainData,
    ChainModel,
    RefinedStats,
    RefineResult,
    SolverStats,
    Unknowns,
    iteration_cap_warning,
    make_result,
)
from exocal.handeye.fk_deviation import DeviationModel, SchurSystem
from exocal.handeye.fk_floor import fk_static_floor
from exocal.vision.detect import BoardObservation
from exocal.vision.pnp import solve_pnp

#: Floors of the estimated FK deviation sigmas: position [m], rotation [rad].
MIN_SIGMA_POS_M = 2e-6
MIN_SIGMA_ROT_RAD = 2e-6
#: Joint-space prior: starting joint sigma [rad], its floor, and a regulariser of J J^T [m^2 or rad^2].
START_SIGMA_JOINT_RAD = 1e-4
MIN_SIGMA_JOINT_RAD = 1e-7
JOINT_PRIOR_EPS = 1e-12
#: Starting guesses: 0.2 mm, 0.02 deg.
START_SIGMA_POS_M = 2e-4
START_SIGMA_ROT_RAD = np.radians(0.02)


@dataclass(frozen=True)
class FKRefineResult(RefinedStats):
    refined: RefineResult  # rigid-chain residuals under the solution; covariance of the FK-aware solve
    sigma_fk_pos_mm: float  # estimated per-frame FK deviation, 1 sigma per axis
    sigma_fk_rot_deg: float
    deviation_pos_mm: Array  # (F,) |position deviation| of each frame
    deviation_rot_deg: Array  # (F,)
    sigma_fk_joint_rad: float | None = None  # with a joint-space prior: the estimated joint sigma
    #: RMS [px] of the fitted model itself: every used corner with its frame's estimated FK deviation applied
    #: (``refined.rms_px`` is the rigid-chain prediction with the same globals, no per-pose corrections)
    corrected_rms_px: float = float("nan")
    corrected_frame_rms_px: Array = dataclasses.field(default_factory=lambda: np.zeros(0))  # (F,) [px]
    #: (F, 6) each frame's estimated deviation ``d_i`` [rot rad, pos m]: its motion is ``B_i exp6(d_i)``
    deviations: Array = dataclasses.field(default_factory=lambda: np.zeros((0, 6)))


def refine_with_fk_errors(
    data: ChainData,
    init: Unknowns,
    free_intrinsics: tuple[int, ...] = (),
    free_scale: bool = False,
    em_rounds: int = 8,
    max_iterations: int = 30,
    later_iterations: int = 2,
    motion_jacobians: Array | None = None,
    converge_last: bool = True,
) -> FKRefineResult:
    """Solve globals and per-frame FK deviations; the deviation sigmas by EM. See the module doc.

    The first EM round iterates to convergence; later rounds (generalised EM) take
    ``later_iterations`` damped Gauss-Newton steps each, which keeps 500 frames fast, and the
    last one (``converge_last``) iterates to convergence again under the variance components
    of the rounds before it (0.2 % from the one after it on a Panda test capture, whose update
    the covariance takes): where the FK errors dominate the corner noise, 2 steps per round left the
    camera rotation 2-4x its 1-sigma off (docs/benchmarks.md, stop 18). ``converged`` is False
    (with a warning in ``refined.warnings``) when the first round, or with ``converge_last``
    the last, reaches ``max_iterations`` before its convergence test.

    ``motion_jacobians`` (F, 6, n_joints): d(deviation)/d(joints) of each frame's robot
    motion. When given, the prior is joint-space, ``d_i ~ N(0, sigma_q^2 J_i J_i^T)``
    with one estimated joint sigma [rad] (errors of the joint readings and of the model
    seen as joint offsets); else per-axis ``diag(sigma_rot^2, sigma_pos^2)``.
    """
    if em_rounds < 1:
        raise ValueError(f"internal: the FK-error solve needs em_rounds >= 1, got {em_rounds}")
    pb = DeviationModel(data, init, free_intrinsics, free_scale)
    F = data.n_frames
    x = ChainModel(data, init, free_intrinsics, free_scale).x0()
    D = np.tile(np.eye(4), (F, 1, 1))
    s_pos, s_rot = START_SIGMA_POS_M, START_SIGMA_ROT_RAD
    r0 = pb.model(D).residuals(x)
    s_px = max(float(np.sqrt(r0 @ r0 / max(len(r0) - len(x), 1))), 1e-3)
    n_eval = 1
    iterations = 0
    initial_cost = cost = 0.0
    first_round_converged = last_round_converged = False
    U = np.tile(np.eye(6), (F, 1, 1))
    G_inv = None
    s_q = START_SIGMA_JOINT_RAD
    if motion_jacobians is not None:
        G = np.einsum("fik,fjk->fij", motion_jacobians, motion_jacobians) + JOINT_PRIOR_EPS * np.eye(6)[None]
        G_inv = np.linalg.inv(G)
    for round_ in range(em_rounds):
        info = _prior_info(F, s_px, s_rot, s_pos, s_q, G_inv)
        damping = Damping(lam=1e-3, lam_min=1e-12, max_tries=12)
        cost, r, dcur = pb.cost(x, D, info)
        if round_ == 0:
            initial_cost = cost
        cap = max_iterations if round_ == 0 or (round_ == em_rounds - 1 and converge_last) else later_iterations
        round_converged = False
        for _ in range(cap):
            iterations += 1
            ne = pb.normal_equations(x, D, r, dcur, info)

            def attempt(
                lam: float, ne: SchurSystem = ne, x: Array = x, D: Array = D, info: Array = info
            ) -> tuple[tuple[Array, Array, Array, Array], float]:
                dg, dd = ne.step(lam)
                D_new = D @ se3.exp6(dd)
                c_new, r_new, d_new = pb.cost(x + dg, D_new, info)
                return (x + dg, D_new, r_new, d_new), c_new

            found = damped_search(damping, cost, attempt)
            n_eval += found.n_evaluations
            U = ne.U
            if found.candidate is None:  # no damped step lowers the cost: a minimum
                round_converged = True
                break
            small = small_decrease(cost, found.cost)
            (x, D, r, dcur), cost = found.candidate, found.cost
            if small:
                round_converged = True
                break
        first_round_converged = first_round_converged if round_ else round_converged
        last_round_converged = round_converged
        # EM update of the variance components (deviation estimates plus their posterior variance)
        d = se3.log6(D)
        cov_d = s_px**2 * np.linalg.inv(U)  # (F, 6, 6), undamped at the last linearisation
        s_px = max(float(np.sqrt(r @ r / max(len(r) - len(x), 1))), 1e-3)
        if G_inv is not None:
            quad = np.einsum("fi,fij,fj->", d, G_inv, d) + np.einsum("fij,fji->", G_inv, cov_d)
            s_q = max(float(np.sqrt(quad / (6 * F))), MIN_SIGMA_JOINT_RAD)
            continue
        s_rot = max(
            float(np.sqrt((np.sum(d[:, :3] ** 2) + np.trace(cov_d[:, :3, :3], axis1=1, axis2=2).sum()) / (3 * F))),
            MIN_SIGMA_ROT_RAD,
        )
        s_pos = max(
            float(np.sqrt((np.sum(d[:, 3:] ** 2) + np.trace(cov_d[:, 3:, 3:], axis1=1, axis2=2).sum()) / (3 * F))),
            MIN_SIGMA_POS_M,
        )
    rigid = ChainModel(data, init, free_intrinsics, free_scale)
    # the covariance's normal matrix at the solution under the final variance components, undamped (the last
    # step tried may be heavily damped: at a minimum every attempt is rejected with a rising damping)
    info = _prior_info(F, s_px, s_rot, s_pos, s_q, G_inv)
    S = pb.normal_equations(x, D, r, se3.log6(D), info).undamped_schur()  # r: the pixel residuals at x, D
    try:
        S_inv = np.asarray(np.linalg.inv(S), dtype=np.float64)
    except np.linalg.LinAlgError as exc:
        raise SolveError("the joint solve is singular: the poses do not constrain every unknown") from exc
    # plus the static corner floor, sized and propagated in this model (fk_floor: the deviations absorb most
    # of the patterns; from the rigid rows it was ~10x too large under FK errors)
    floor = fk_static_floor(pb, x, D, info)
    cov = np.asarray(s_px**2 * S_inv + floor, dtype=np.float64)
    n_obs = max(len(data.object_points_m), 1)
    # converged: the rounds that iterate to convergence (the first; the last with converge_last) met their test
    # within max_iterations (the others take later_iterations steps each by design, not against a cap)
    converged = first_round_converged and (last_round_converged or not converge_last)
    stats = SolverStats(converged, iterations, 0.5 * initial_cost / n_obs, 0.5 * cost / n_obs, n_eval)
    warnings = () if converged else (iteration_cap_warning("the FK-error solve", max_iterations, stats),)
    refined = make_result(
        data, rigid.unknowns(x), rigid.residuals(x), rigid.param_names, cov, cov, s_px**2, stats, warnings, floor
    )  # rigid-chain residuals: what a user predicts with FK at run time
    d = se3.log6(D)
    if G_inv is not None and motion_jacobians is not None:  # per-axis equivalent of sigma_q^2 J J^T
        diag = np.einsum("fik,fik->fi", motion_jacobians, motion_jacobians).mean(axis=0) * s_q**2
        s_rot, s_pos = float(np.sqrt(diag[:3].mean())), float(np.sqrt(diag[3:].mean()))
    sq = np.sum(r.reshape(-1, 2) ** 2, axis=1)  # r: the pixel residuals with the deviations D, at x
    n_f = np.bincount(data.frame_index, minlength=F)
    return FKRefineResult(
        refined,
        s_pos * 1000.0,
        float(np.degrees(s_rot)),
        np.linalg.norm(d[:, 3:], axis=1) * 1000.0,
        np.degrees(np.linalg.norm(d[:, :3], axis=1)),
        s_q if G_inv is not None else None,
        corrected_rms_px=float(np.sqrt(sq.mean())),
        corrected_frame_rms_px=np.sqrt(np.bincount(data.frame_index, sq, F) / np.maximum(n_f, 1)),
        deviations=d,
    )


def _prior_info(F: int, s_px: float, s_rot: float, s_pos: float, s_q: float, G_inv: Array | None) -> Array:
    """(F, 6, 6) the deviation prior's information in px^2 per unit^2: per-axis, or joint-space (``G_inv``)."""
    if G_inv is None:
        return np.tile(np.diag([s_px**2 / s_rot**2] * 3 + [s_px**2 / s_pos**2] * 3), (F, 1, 1))
    return np.asarray(G_inv * (s_px**2 / s_q**2), dtype=np.float64)


def motion_jacobians(robot: RobotModel, joints_rad: Sequence[Array], mode: str, eps_rad: float = 1e-6) -> Array:
    """(F, 6, n) derivative of each frame's motion deviation ``log(B^-1 B(q + dq))`` w.r.t. the joints."""
    from exocal.handeye.closed_form import chain_motion

    out = []
    for q in joints_rad:
        q = np.asarray(q, dtype=np.float64)
        B_inv = se3.invert(chain_motion(robot.T_hand_in_world(q), mode))
        steps = np.stack([B_inv @ chain_motion(robot.T_hand_in_world(q + eps_rad * e), mode) for e in np.eye(len(q))])
        out.append((se3.log6(steps) / eps_rad).T)
    return np.stack(out)


def fk_F_dofs(final: RefineResult, n_frames: int) -> tuple[int, int]:
    n_res = 2 * len(final.residuals_px)
    return max(6 * n_frames - 12, 1), max(n_res - 6 * n_frames - len(final.param_names) + 12, 1)


def f_quantile(d1: float, d2: float, p: float) -> float:
    """The ``p`` quantile of the F(d1, d2) distribution by Paulson's normal approximation of its cube root:
    within 0.7 % of the exact one for d1 >= 36, d2 >= 30 at p = 0.999, the dofs the model selection meets (>= 8
    frames: d1 = 6F - 12 >= 36); scipy.special would cost ~0.3 s to import."""
    z = statistics.NormalDist().inv_cdf(p)
    a, b = 2.0 / (9.0 * d1), 2.0 / (9.0 * d2)
    A, B = 1.0 - b, 1.0 - a
    q = A * A - z * z * b
    disc = max(A * A * B * B - q * (B * B - z * z * a), 0.0)
    y = (A * B + np.sqrt(disc)) / q if q > 0 else np.inf
    return float(y**3)


def fk_excess_statistic(final: RefineResult, obs: Sequence[BoardObservation]) -> float:
    """F statistic: does the rigid chain fit worse than free per-frame board poses (PnP)?

    Under accurate FK and independent corner noise it follows F(6F - 12, 2N - 6F - P + 12);
    robot FK errors make it large. Each frame's PnP uses the solved intrinsics and print scale.
    """
    u = final.unknowns
    K, dist = K_dist_from_vector(u.intrinsics)
    ssr_pnp = 0.0
    for o in obs:
        r = solve_pnp(u.board_scale * o.object_points_m, o.image_points_px, K, dist, covariance=False)
        ssr_pnp += float(np.sum(r.residuals_px**2))
    ssr_rigid = float(np.sum(final.residuals_px**2))
    d1, d2 = fk_F_dofs(final, len(obs))
    return max(ssr_rigid - ssr_pnp, 0.0) / d1 / max(ssr_pnp / d2, 1e-30)
