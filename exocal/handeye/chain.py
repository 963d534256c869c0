"""Joint refinement: every corner of every frame through the robot chain.

For frame i with robot motion ``B_i`` (:func:`exocal.handeye.closed_form.chain_motion`), a
board corner ``X`` (board frame, spec size) is predicted at

    ``uv = project(K, dist, inv(A) @ B_i @ C @ (s * X))``

and Levenberg-Marquardt (:mod:`exocal.estimation.lm`) minimises the pixel residuals over ``A``
(the camera in its *mount*, the frame it is fixed to: world for eye_to_hand, hand for eye_in_hand),
``C`` (the board in its mount: hand for eye_to_hand, world for eye_in_hand), optionally the
intrinsics ``[fx, fy, cx, cy, k1, k2, p1, p2, k3]`` and the board print scale
``s``. Poses are parametrised locally, ``R = R0 Exp(w)``, ``t = t0 + R0 v``,
with an analytic Jacobian. ``A`` / ``B`` / ``C`` are the names of this maths only: the results
call them ``T_cam_in_mount`` and ``T_board_in_mount``.

Uncertainty: the reported covariance is cluster-robust with one cluster per
frame (CR2, Bell & McCaffrey's bias-reduced sandwich). Errors within a frame are
correlated in practice: robot FK errors move all corners of a frame together, and
blur or print defects shift every corner of a marker alike; the textbook
``s^2 (J^T J)^-1`` assumes independent corners. Measured on the MuJoCo Panda
(20 poses, 10 trials each, RMS error / reported sigma per axis): without FK noise
textbook 0.48-0.92, CR2 0.88-1.34; with 2e-4 rad joint noise textbook 8-11
(over-confident), CR2 0.93-1.18. The textbook covariance stays available as
``cov_params_independent``.

A static floor is added (:func:`static_floor`): corner-fit errors that are the same in every frame
(blur letting neighbouring edges into a corner fit, texture filtering, print defects) do not average
away over frames, and the part of them the unknowns can absorb (a change of the camera distance, the
focal length, the print scale) leaves nothing in the residuals, so neither covariance above sees it:
with hundreds of frames both shrink as ``1/sqrt(N)`` below the error it leaves. The floor takes two such
patterns the chain does not model: every corner moved out of its marker by one common number of pixels
(a marker-size bias) and, when the print scale is fixed, the board scaled as a whole (a board-size
bias). Their sizes are estimated from the residuals (the part of each pattern the unknowns cannot
absorb shows there), and the solution shift that size implies is propagated through the chain's
Jacobian without dividing by the number of frames
(:func:`exocal.estimation.uncertainty.unmodelled_pattern_covariance`). Measured on the 1280x720 MuJoCo
Panda (bench/bench_sigma_frames.py, docs/benchmarks.md): the data put the marker-size bias at -0.046 px
(sharp) and -0.10 px (blurred) against -0.044 / -0.096 px measured from the renders' truth, and the two
patterns together keep err/sigma in range with K given and unknown, where one pattern alone (or a
fixed multiple of the residual RMS) over-covers with K given (err/sigma 0.1-0.3). Independent per-corner
static errors were tried first: over varied views they average out like noise and the CR2 already
covers them (synthetic err/sigma 1.08 at 320 frames without any floor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import SolveError
from exocal.estimation.lm import levenberg_marquardt
from exocal.estimation.uncertainty import (
    cr2_cluster_covariance,
    residual_sigma2,
    static_error_covariance,
    unmodelled_pattern_covariance,
)
from exocal.geometry.projection import project_camera_points
from exocal.geometry.se3 import Array
from exocal.handeye.chain_model import ChainData, ChainModel, Unknowns

__all__ = ["ChainData", "ChainModel", "Unknowns"]  # also where they were before handeye.chain_model


@dataclass(frozen=True)
class RefineResult:
    unknowns: Unknowns
    residuals_px: Array  # (N, 2) predicted - observed
    frame_rms_px: Array  # (F,)
    rms_px: float
    param_names: tuple[str, ...]
    cov_params: Array  # (P, P) at the solution (local parametrisation, re-centred), frame-clustered CR2
    cov_params_independent: Array  # (P, P) s^2 (J^T J)^-1: every corner independent
    cov_cam_in_mount: Array  # (6, 6) tangent [rot rad, pos m] of T_cam_in_mount (uncertainty.pose_tangent)
    cov_board_in_mount: Array  # (6, 6) tangent of T_board_in_mount
    sigma2_px2: float
    n_evaluations: int
    converged: bool  # the solver stopped by its convergence test, not at its iteration cap
    iterations: int
    initial_cost_per_obs: float  # 0.5 * sum of (robustified) squared residuals [px^2] per corner, at the start
    final_cost_per_obs: float  # the same at the solution
    warnings: tuple[str, ...] = ()  # e.g. the iteration cap was reached
    cov_params_static: Array | None = None  # (P, P) the static floor's part of cov_params (static_floor)


class RefinedStats:
    """The solver statistics of a result built on a :class:`RefineResult` (its ``refined``): the final joint
    solve's convergence, iterations and costs."""

    refined: RefineResult

    @property
    def converged(self) -> bool:
        """The final joint solve met its convergence test (False: it stopped at its iteration cap)."""
        return self.refined.converged

    @property
    def iterations(self) -> int:
        return self.refined.iterations

    @property
    def initial_cost_per_obs(self) -> float:
        """0.5 * (robustified) squared residual [px^2] per corner at the start of the final solve (the FK-error
        model: pixels plus the deviation prior)."""
        return self.refined.initial_cost_per_obs

    @property
    def final_cost_per_obs(self) -> float:
        return self.refined.final_cost_per_obs


#: Largest condition number of the column-normalised normal matrix (measured: <= 1e7 on healthy captures
#: with free intrinsics and scale, ~1e16 when all rotations share one axis).
MAX_CONDITION = 1e12
#: A singular solve with fewer poses than this is blamed on their number, not on how the robot moved.
FEW_POSES = 6

#: Iteration cap of the joint solve (healthy captures converge in ~5-20).
MAX_ITERATIONS = 100


def refine(
    data: ChainData,
    init: Unknowns,
    free_intrinsics: tuple[int, ...] = (),
    free_scale: bool = False,
    loss: str = "linear",
    f_scale_px: float = 1.0,
    max_iterations: int = MAX_ITERATIONS,
    static_corner_px: float | None = None,
) -> RefineResult:
    """Solve, re-centre on the solution, and return the covariance there (frame-clustered CR2 plus the
    static floor, :func:`static_floor`: ``static_corner_px`` None estimates it from the residuals, a number
    [px] is a known marker-size bias, 0 none; see the module docstring).

    A solve that reaches ``max_iterations`` before its convergence test is returned with
    ``converged=False`` and a warning that says so.
    """
    if data.n_frames < 3:
        raise SolveError(f"the joint solve needs >= 3 usable poses, got {data.n_frames}")
    model = ChainModel(data, init, free_intrinsics, free_scale)
    sol = levenberg_marquardt(
        model.residuals, model.jacobian, model.x0(), loss=loss, f_scale=f_scale_px, max_iterations=max_iterations
    )
    if not np.all(np.isfinite(sol.x)):
        raise SolveError("the joint solve diverged (non-finite parameters)")
    u = model.unknowns(sol.x)
    centred = ChainModel(data, u, free_intrinsics, free_scale)
    x = centred.x0()
    r = centred.residuals(x)
    J = centred.jacobian(x)
    s2 = residual_sigma2(r, centred.n_params)
    singular = f"the joint solve is singular: its {data.n_frames} poses do not constrain every unknown " + (
        f"(too few to tell the camera's pose, the board's{' and the intrinsics' if free_intrinsics else ''} "
        f"apart); add poses: {FEW_POSES} or more, rotating about different axes"
        if data.n_frames < FEW_POSES
        else "(degenerate robot motion, e.g. every rotation about one axis); add poses rotating about other axes"
    )
    JtJ = J.T @ J
    d = np.sqrt(np.diag(JtJ))
    # a numerically singular J^T J inverts without error into a meaningless (even negative) covariance
    if not np.all(d > 0) or np.linalg.cond(JtJ / np.outer(d, d)) > MAX_CONDITION:
        raise SolveError(singular)
    try:
        JtJ_inv = np.asarray(np.linalg.inv(JtJ), dtype=np.float64)
    except np.linalg.LinAlgError as exc:
        raise SolveError(singular) from exc
    cov_ind = np.asarray(s2 * JtJ_inv, dtype=np.float64)
    cov = cr2_cluster_covariance(J, r, np.repeat(data.frame_index, 2), JtJ_inv)
    floor = static_floor(centred, x, JtJ_inv, static_corner_px)
    cov = cov + floor
    n_obs = max(len(data.object_points_m), 1)
    stats = SolverStats(sol.converged, sol.iterations, sol.initial_cost / n_obs, sol.cost / n_obs, sol.n_evaluations)
    warnings = () if sol.converged else (iteration_cap_warning("the joint solve", max_iterations, stats),)
    return make_result(data, u, r, centred.param_names, cov, cov_ind, s2, stats, warnings, floor)


def marker_squares(X: Array) -> bool:
    """Whether the (N, 3) [m] board points are markers: consecutive groups of 4 corners that are squares."""
    if len(X) == 0 or len(X) % 4:
        return False
    G = np.asarray(X, dtype=np.float64).reshape(-1, 4, 3)
    sides = np.linalg.norm(G - np.roll(G, -1, axis=1), axis=2)  # (M, 4)
    diags = np.linalg.norm(G[:, :2] - G[:, 2:], axis=2)  # (M, 2)
    a = sides[:, :1]
    return bool(np.all(a > 0) and np.allclose(sides, a, rtol=1e-6) and np.allclose(diags, np.sqrt(2) * a, rtol=1e-6))


def static_floor(model: ChainModel, x: ArrayLike, JtJ_inv: Array, static_corner_px: float | None = None) -> Array:
    """(P, P) the covariance of ``model``'s parameters from static corner errors (see the module docstring),
    at ``x`` with ``JtJ_inv`` the inverse normal matrix there.

    ``static_corner_px`` None: two static patterns the chain does not carry, their sizes estimated from its
    residuals (:func:`exocal.estimation.uncertainty.unmodelled_pattern_covariance`): every corner moved
    out of (or into) its marker by one common number of pixels (a marker-size bias, as blur or texture
    filtering leave in corner fits whatever the view), and, when the print scale is fixed, the whole
    board scaled (an apparent board-size bias). A number: a known marker-size bias of that many pixels
    (1 sigma), without the board-size pattern; 0: no floor. Markers are the consecutive groups of 4
    corners of :class:`ChainData`; data that are not squares in groups of 4 (e.g. ChArUco chessboard
    corners) get no floor (see :func:`marker_squares`).
    """
    X = np.asarray(model.data.object_points_m, dtype=np.float64)
    if static_corner_px == 0 or not marker_squares(X):
        return np.zeros_like(JtJ_inv)
    J = model.jacobian(x)
    grow = marker_growth(model, x)  # (N, 2) px per px of marker growth
    if static_corner_px is not None:
        return static_error_covariance(J, np.zeros(len(X), dtype=np.int64), JtJ_inv, static_corner_px, grow[:, :, None])
    patterns = [grow.reshape(-1)]
    if not model.free_scale:  # the print scale's Jacobian column: the board scaled about its origin
        scaled = ChainModel(model.data, model.unknowns(x), model.free_intrinsics, True)
        patterns.append(scaled.jacobian(scaled.x0())[:, -1])
    r = model.residuals(x)
    JtJ_inv_fit = np.asarray(np.linalg.inv(J.T @ J), dtype=np.float64)
    cov, _, _ = unmodelled_pattern_covariance(
        J, r, np.stack(patterns, axis=1), np.repeat(model.data.frame_index, 2), JtJ_inv, JtJ_inv_fit
    )
    return cov


def marker_growth(model: ChainModel, x: ArrayLike) -> Array:
    """(N, 2) image motion of each corner [px] when every marker grows by one pixel per corner: each corner
    moved one pixel (at its distance, ``z / fx``) away from its marker's centre in the board plane."""
    X = np.asarray(model.data.object_points_m, dtype=np.float64)
    u = model.unknowns(x)
    _, RB, P = model.points(u)
    proj = project_camera_points(P, u.intrinsics, intrinsics_jacobian=False)  # only d_uv_d_P
    MC = np.einsum("ji,njk->nik", u.T_cam_in_mount[:3, :3], RB) @ u.T_board_in_mount[:3, :3]
    A = u.board_scale * (proj.d_uv_d_P @ MC[:, :, :2])  # (N, 2, 2): image motion per board-plane metre
    out = (X.reshape(-1, 4, 3) - X.reshape(-1, 4, 3).mean(axis=1, keepdims=True)).reshape(-1, 3)[:, :2]
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)  # (N, 2) away from the marker centre
    m_per_px = P[:, 2] / float(u.intrinsics[0])  # (N,) [m / px] at each corner's distance
    return np.asarray(np.einsum("nij,nj->ni", A, out) * m_per_px[:, None], dtype=np.float64)


@dataclass(frozen=True)
class SolverStats:
    """How a solve ended (cost: 0.5 * sum of squared residuals [px^2] per corner)."""

    converged: bool
    iterations: int
    initial_cost_per_obs: float
    final_cost_per_obs: float
    n_evaluations: int


def iteration_cap_warning(what: str, max_iterations: int, stats: SolverStats) -> str:
    return (
        f"{what} stopped at its iteration cap (`max_iterations` = {max_iterations}) before converging "
        f"(cost per corner {stats.initial_cost_per_obs:.4g} -> {stats.final_cost_per_obs:.4g} px^2): "
        "the result may not be the minimum"
    )


def make_result(
    data: ChainData,
    u: Unknowns,
    r: Array,
    param_names: tuple[str, ...],
    cov: Array,
    cov_ind: Array,
    sigma2_px2: float,
    stats: SolverStats,
    warnings: tuple[str, ...] = (),
    cov_static: Array | None = None,
) -> RefineResult:
    """A :class:`RefineResult` from residuals (2N,) [px] and the parameter covariance at ``u``.

    The pose covariances are expressed in :func:`exocal.estimation.uncertainty.pose_tangent` form:
    ``t = t0 + R0 v`` makes the position block ``R0 cov_v R0^T``.
    """
    G_A, G_C = np.eye(6), np.eye(6)
    G_A[3:, 3:] = u.T_cam_in_mount[:3, :3]
    G_C[3:, 3:] = u.T_board_in_mount[:3, :3]
    res = r.reshape(-1, 2)
    sq = np.sum(res**2, axis=1)
    frame_rms = np.sqrt(
        np.bincount(data.frame_index, sq, data.n_frames)
        / np.maximum(np.bincount(data.frame_index, minlength=data.n_frames), 1)
    )
    return RefineResult(
        unknowns=u,
        residuals_px=res,
        frame_rms_px=frame_rms,
        rms_px=float(np.sqrt(np.mean(sq))),
        param_names=param_names,
        cov_params=cov,
        cov_params_independent=cov_ind,
        cov_cam_in_mount=G_A @ cov[0:6, 0:6] @ G_A.T,
        cov_board_in_mount=G_C @ cov[6:12, 6:12] @ G_C.T,
        sigma2_px2=sigma2_px2,
        n_evaluations=stats.n_evaluations,
        converged=stats.converged,
        iterations=stats.iterations,
        initial_cost_per_obs=stats.initial_cost_per_obs,
        final_cost_per_obs=stats.final_cost_per_obs,
        warnings=warnings,
        cov_params_static=cov_static,
    )
