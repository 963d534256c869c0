"""Joint refinement that models robot FK errors: each frame's hand pose may deviate a little.

The rigid chain (:mod:`exocal.refine`) treats the robot's forward kinematics as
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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.errors import SolveError
from exocal.geometry import se3
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.projection import K_dist_from_vector, project_camera_points
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, RefineResult, Unknowns, make_result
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
class FKRefineResult:
    refined: RefineResult  # rigid-chain residuals under the solution; covariance of the FK-aware solve
    sigma_fk_pos_mm: float  # estimated per-frame FK deviation, 1 sigma per axis
    sigma_fk_rot_deg: float
    deviation_pos_mm: Array  # (F,) |position deviation| of each frame
    deviation_rot_deg: Array  # (F,)
    sigma_fk_joint_rad: float | None = None  # with a joint-space prior: the estimated joint sigma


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
        m = self.model(D)
        Jg = m.jacobian(x)
        u = m.unknowns(x)
        Xs, RB, P = m.points(u)
        X_link = Xs @ u.T_board_in_mount[:3, :3].T + u.T_board_in_mount[:3, 3]
        M = np.einsum("ji,njk->nik", u.T_cam_in_mount[:3, :3], RB)  # R_A^T R_B'
        dP = se3.point_right_jacobian(M, X_link)  # (N, 3, 6): right perturbation of B'
        Jd = project_camera_points(P, u.intrinsics).d_uv_d_P @ dP
        return Jg, Jd, P

    def sums(self, per_point: Array) -> Array:
        """Sum (N, ...) per-point arrays over each frame -> (F, ...)."""
        return np.add.reduceat(per_point, self.starts, axis=0)


def refine_with_fk_errors(
    data: ChainData,
    init: Unknowns,
    free_intrinsics: tuple[int, ...] = (),
    free_scale: bool = False,
    em_rounds: int = 8,
    max_iterations: int = 30,
    later_iterations: int = 2,
    motion_jacobians: Array | None = None,
) -> FKRefineResult:
    """Solve globals and per-frame FK deviations; the deviation sigmas by EM. See the module doc.

    The first EM round iterates to convergence; later rounds (generalised EM) take
    ``later_iterations`` damped Gauss-Newton steps each, which keeps 500 frames fast.

    ``motion_jacobians`` (F, 6, n_joints): d(deviation)/d(joints) of each frame's robot
    motion. When given, the prior is joint-space, ``d_i ~ N(0, sigma_q^2 J_i J_i^T)``
    with one estimated joint sigma [rad] (errors of the joint readings and of the model
    seen as joint offsets); else per-axis ``diag(sigma_rot^2, sigma_pos^2)``.
    """
    pb = DeviationModel(data, init, free_intrinsics, free_scale)
    F = data.n_frames
    x = ChainModel(data, init, free_intrinsics, free_scale).x0()
    D = np.tile(np.eye(4), (F, 1, 1))
    s_pos, s_rot = START_SIGMA_POS_M, START_SIGMA_ROT_RAD
    r0 = pb.model(D).residuals(x)
    s_px = max(float(np.sqrt(r0 @ r0 / max(len(r0) - len(x), 1))), 1e-3)
    n_eval = 1
    S = np.eye(len(x))
    U = np.tile(np.eye(6), (F, 1, 1))
    G_inv = None
    s_q = START_SIGMA_JOINT_RAD
    if motion_jacobians is not None:
        G = np.einsum("fik,fjk->fij", motion_jacobians, motion_jacobians) + JOINT_PRIOR_EPS * np.eye(6)[None]
        G_inv = np.linalg.inv(G)
    for round_ in range(em_rounds):
        if G_inv is None:
            info = np.tile(np.diag([s_px**2 / s_rot**2] * 3 + [s_px**2 / s_pos**2] * 3), (F, 1, 1))
        else:
            info = G_inv * (s_px**2 / s_q**2)
        lam = 1e-3
        cost, r, dcur = pb.cost(x, D, info)
        for _ in range(max_iterations if round_ == 0 else later_iterations):
            Jg, Jd, _ = pb.linearise(x, D)
            N = len(Jd)
            Jg3 = Jg.reshape(N, 2, -1)
            r2 = r.reshape(N, 2)
            Hgg = Jg.T @ Jg
            bg = Jg.T @ r
            U = pb.sums(np.einsum("nki,nkj->nij", Jd, Jd)) + info
            W = pb.sums(np.einsum("nkp,nkj->npj", Jg3, Jd))  # (F, P, 6)
            bd = pb.sums(np.einsum("nki,nk->ni", Jd, r2)) + np.einsum("fij,fj->fi", info, dcur)  # (F, 6)
            improved = False
            for _ in range(12):
                Ud = U + lam * np.einsum("fii->fi", U)[:, :, None] * np.eye(6)[None]
                Ui = np.linalg.inv(Ud)
                WUi = np.einsum("fpj,fjk->fpk", W, Ui)
                S = Hgg - np.einsum("fpk,fqk->pq", WUi, W)
                rhs = bg - np.einsum("fpk,fk->p", WUi, bd)
                Sd = S + lam * np.diag(np.maximum(np.diag(Hgg), 1e-12))
                try:
                    dg = -np.linalg.solve(Sd, rhs)
                except np.linalg.LinAlgError:
                    lam *= 10
                    continue
                dd = -np.einsum("fij,fj->fi", Ui, bd + np.einsum("fpj,p->fj", W, dg))
                D_new = D @ se3.exp6(dd)
                x_new = x + dg
                c_new, r_new, d_new = pb.cost(x_new, D_new, info)
                n_eval += 1
                if np.isfinite(c_new) and c_new <= cost:
                    small = cost - c_new <= 1e-10 * max(cost, 1e-300)
                    x, D, cost, r, dcur = x_new, D_new, c_new, r_new, d_new
                    lam = max(lam / 10, 1e-12)
                    improved = True
                    break
                lam *= 10
            if not improved or small:
                break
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
    try:
        cov = np.asarray(s_px**2 * np.linalg.inv(S), dtype=np.float64)
    except np.linalg.LinAlgError as exc:
        raise SolveError("the joint solve is singular: the poses do not constrain every unknown") from exc
    refined = make_result(
        data, rigid.unknowns(x), rigid.residuals(x), rigid.param_names, cov, cov, s_px**2, n_eval
    )  # rigid-chain residuals: what a user predicts with FK at run time
    d = se3.log6(D)
    if G_inv is not None and motion_jacobians is not None:  # per-axis equivalent of sigma_q^2 J J^T
        diag = np.einsum("fik,fik->fi", motion_jacobians, motion_jacobians).mean(axis=0) * s_q**2
        s_rot, s_pos = float(np.sqrt(diag[:3].mean())), float(np.sqrt(diag[3:].mean()))
    return FKRefineResult(
        refined,
        s_pos * 1000.0,
        float(np.degrees(s_rot)),
        np.linalg.norm(d[:, 3:], axis=1) * 1000.0,
        np.degrees(np.linalg.norm(d[:, :3], axis=1)),
        s_q if G_inv is not None else None,
    )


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
