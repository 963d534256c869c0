"""The hand-eye pipeline after detection: intrinsics, PnP, closed form, joint solve, outliers.

Pure: takes per-frame board observations and robot poses, returns a
:class:`SolveOutcome` with residual statistics and uncertainty.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from exocal.errors import SolveError
from exocal.estimation.uncertainty import Sigma, sigma_from_cov
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.projection import INTRINSIC_NAMES, K_dist_from_vector, intrinsics_vector
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye import diagnostics
from exocal.handeye.chain import MAX_ITERATIONS, ChainData, ChainModel, RefineResult, Unknowns, refine
from exocal.handeye.fk_errors import fk_excess_statistic, fk_F_dofs, motion_jacobians, refine_with_fk_errors
from exocal.vision import intrinsics, pnp
from exocal.vision.detect import BoardObservation

MIN_POSES = 3
#: Frames used for the closed-form initial guess and the initial intrinsics (evenly spread).
MAX_INIT_FRAMES = 40
#: A marker is dropped when a corner is this many times the median PnP corner residual away from
#: its own frame's PnP (and more than MARKER_OUTLIER_MIN_PX): a detection glitch, not robot error.
MARKER_OUTLIER_FACTOR = 8.0
MARKER_OUTLIER_MIN_PX = 0.2
MIN_MARKERS_KEPT = 2
#: Warn when the estimated per-pose FK error exceeds these (1 sigma per axis).
FK_WARN_MM = 0.5
FK_WARN_DEG = 0.05
#: Significance level of the test for robot FK errors (rigid chain vs free per-frame board poses).
FK_TEST_ALPHA = 1e-3


class CameraMovedError(SolveError):
    """The frames split into two groups that each fit a different camera pose."""


@dataclass(frozen=True)
class SolveOptions:
    mode: str = "eye_to_hand"
    K_hint: Array | None = None  # (3, 3)
    dist_hint: Array | None = None  # (5,)
    fix_intrinsics: bool | None = None  # None: fixed when K_hint is given
    dist_model: str = "full"
    board_scale: float | None = None  # fixed measured scale; None: estimate (unless assume_exact_board)
    assume_exact_board: bool = False
    min_corners: int = 8
    use_frames: Sequence[int] | None = None
    reject_outliers: bool = True
    model_fk_errors: bool = True  # per-frame robot FK deviations with estimated sigmas (handeye.fk_errors)
    max_iterations: int | None = None  # iteration cap of each joint solve (None: each solver's default)


@dataclass
class FrameOutcome:
    index: int
    n_corners: int
    used: bool
    rms_px: float | None = None
    pnp_rms_px: float | None = None
    reject_reason: str | None = None
    n_markers_added: int = 0  # markers refineDetectedMarkers recovered (checked against the board)


@dataclass
class SolveOutcome:
    """The solved chain. The camera and the board are each rigidly fixed to a *mount*, the frame
    named by :meth:`mounts`: eye_to_hand ``T_cam_in_mount = T_cam_in_world`` and
    ``T_board_in_mount = T_board_in_hand``; eye_in_hand ``T_cam_in_mount = T_cam_in_hand`` and
    ``T_board_in_mount = T_board_in_world``."""

    mode: str
    T_cam_in_mount: Array  # (4, 4) [m] camera in its mount (world: eye_to_hand, hand: eye_in_hand)
    T_board_in_mount: Array  # (4, 4) [m] board in its mount (hand: eye_to_hand, world: eye_in_hand)
    K: Array
    dist: Array
    board_scale: float
    board_scale_sigma: float | None
    sigma_cam_in_mount: Sigma
    sigma_board_in_mount: Sigma
    intrinsics_sigma: dict[str, float]
    refined: RefineResult
    frames: list[FrameOutcome]
    used: list[int]  # frame indices in the final solve
    closed_form: handeye.ChainEstimate
    T_board_in_cam_pnp: dict[int, Array]
    intrinsics_rms_px: float | None
    n_markers_dropped: int = 0  # markers inconsistent with their own frame's PnP (detection glitches)
    fk_test_F: float | None = None  # F statistic of the per-frame excess of the rigid chain over free PnP
    fk_sigma_pos_mm: float | None = None  # estimated robot FK error per pose (1 sigma per axis)
    fk_sigma_rot_deg: float | None = None
    fk_sigma_joint_rad: float | None = None  # with joint positions: the estimated joint-space sigma
    warnings: list[str] = field(default_factory=list)

    @property
    def converged(self) -> bool:
        """The final joint solve met its convergence test (False: it stopped at its iteration cap)."""
        return self.refined.converged

    @property
    def iterations(self) -> int:
        return self.refined.iterations

    @property
    def initial_cost_per_obs(self) -> float:
        """0.5 * squared residual [px^2] per corner at the start of the final solve."""
        return self.refined.initial_cost_per_obs

    @property
    def final_cost_per_obs(self) -> float:
        return self.refined.final_cost_per_obs

    @property
    def mounts(self) -> tuple[str, str]:
        """(frame the camera is fixed to, frame the board is fixed to): ("world", "hand") or ("hand", "world")."""
        return ("world", "hand") if self.mode == "eye_to_hand" else ("hand", "world")

    @property
    def rms_px(self) -> float:
        return self.refined.rms_px


def chain_data(obs: Sequence[BoardObservation], B: Sequence[Array]) -> ChainData:
    return ChainData(
        object_points_m=np.concatenate([o.object_points_m for o in obs]),
        image_points_px=np.concatenate([o.image_points_px for o in obs]),
        frame_index=np.concatenate([np.full(o.n_corners, k) for k, o in enumerate(obs)]),
        B=np.stack(B),
    )


def frame_rms(u: Unknowns, obs: BoardObservation, B: Array) -> float:
    """Chain RMS [px] of one frame under a solution."""
    return float(frames_rms(u, [obs], [B])[0])


def frames_rms(u: Unknowns, obs: Sequence[BoardObservation], B: Sequence[Array]) -> Array:
    """(F,) chain RMS [px] of each frame under a solution (one vectorised evaluation)."""
    data = chain_data(obs, B)
    m = ChainModel(data, u, (), False)
    sq = np.sum(m.residuals(m.x0()).reshape(-1, 2) ** 2, axis=1)
    n = np.bincount(data.frame_index, minlength=len(obs))
    return np.sqrt(np.bincount(data.frame_index, sq, len(obs)) / np.maximum(n, 1))


def spread(indices: Sequence[int], k: int = MAX_INIT_FRAMES) -> list[int]:
    """At most ``k`` of ``indices``, evenly spread."""
    if len(indices) <= k:
        return list(indices)
    return [indices[round(j)] for j in np.linspace(0, len(indices) - 1, k)]


def solve_chain(
    observations: Sequence[BoardObservation | None],
    T_hand_in_world: Sequence[Array],
    image_size: tuple[int, int],
    options: SolveOptions,
    joint_positions: Sequence[Array | None] | None = None,
    robot: RobotModel | None = None,
) -> SolveOutcome:
    """Everything after detection. ``observations[i]`` is None where the board was not found.

    ``joint_positions`` (per frame, [rad]) and ``robot``, when given, shape the prior of
    the robot FK errors in joint space (see :func:`exocal.handeye.fk_errors.refine_with_fk_errors`).
    """
    n = len(observations)
    frames = [
        FrameOutcome(i, 0 if o is None else o.n_corners, False, n_markers_added=0 if o is None else o.n_markers_added)
        for i, o in enumerate(observations)
    ]
    allowed = set(range(n)) if options.use_frames is None else set(options.use_frames)
    candidates: list[int] = []
    for f, o in zip(frames, observations, strict=True):
        if f.index not in allowed:
            f.reject_reason = "excluded by `use_frames`"
        elif o is None or o.n_corners == 0:
            f.reject_reason = "board not detected"
        elif o.n_corners < options.min_corners:
            f.reject_reason = f"only {o.n_corners} corners (need >= {options.min_corners})"
        else:
            candidates.append(f.index)
    if len(candidates) < MIN_POSES:
        raise SolveError(
            f"too few usable poses: {len(candidates)} of {n} frames show the board with >= {options.min_corners} "
            f"corners (need >= {MIN_POSES}); add poses where the whole board is visible"
        )
    obs: dict[int, BoardObservation] = {i: o for i in candidates if (o := observations[i]) is not None}

    # intrinsics
    fix = options.fix_intrinsics if options.fix_intrinsics is not None else options.K_hint is not None
    intr_rms = None
    if fix:
        if options.K_hint is None:
            raise SolveError("`fix_intrinsics` needs K: capture.json camera.K (or an intrinsics file)")
        K = np.asarray(options.K_hint, dtype=np.float64)
        dist = np.zeros(5) if options.dist_hint is None else np.asarray(options.dist_hint, dtype=np.float64)
    else:
        views = spread(candidates)
        fit = intrinsics.calibrate(
            [obs[i].object_points_m for i in views],
            [obs[i].image_points_px for i in views],
            image_size,
            options.dist_model,
            options.K_hint,
        )
        K, dist, intr_rms = fit.K, fit.dist, fit.rms_px

    # per-frame PnP; markers whose corners disagree with their own frame's PnP are dropped
    pnp_res = {
        i: pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, K, dist, covariance=False) for i in candidates
    }
    norms = np.concatenate([np.linalg.norm(r.residuals_px, axis=1) for r in pnp_res.values()])
    thr = max(MARKER_OUTLIER_FACTOR * float(np.median(norms)), MARKER_OUTLIER_MIN_PX)
    n_dropped = 0
    T_pnp: dict[int, Array] = {}
    for i in candidates:
        r = pnp_res[i]
        o = obs[i]
        bad = np.linalg.norm(r.residuals_px, axis=1).reshape(-1, o.points_per_id).max(axis=1) > thr
        if bad.any() and (~bad).sum() * o.points_per_id >= 4 * MIN_MARKERS_KEPT:
            obs[i] = o.subset(~bad)
            frames[i].n_corners = obs[i].n_corners
            n_dropped += int(bad.sum())
            r = pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, K, dist, covariance=False)
        T_pnp[i] = r.T_board_in_cam
        frames[i].pnp_rms_px = r.rms_px
    B = {i: handeye.chain_motion(np.asarray(T_hand_in_world[i]), options.mode) for i in candidates}

    init_frames = spread(candidates)
    init = handeye.best_closed_form([B[i] for i in init_frames], [T_pnp[i] for i in init_frames])
    free_scale = options.board_scale is None and not options.assume_exact_board
    scale0 = 1.0 if options.board_scale is None else float(options.board_scale)
    free_intr: tuple[int, ...] = (
        () if fix else (0, 1, 2, 3, *(4 + k for k in intrinsics.DIST_MODELS[options.dist_model]))
    )

    u = Unknowns(init.T_cam_in_mount, init.T_board_in_mount, intrinsics_vector(K, dist), scale0)
    try:
        u, used, outliers = _fit_with_outliers(
            obs, B, candidates, u, free_scale, options.reject_outliers, options.max_iterations or MAX_ITERATIONS
        )
    except SolveError:
        _check_camera_moved(candidates, B, T_pnp)
        raise
    if len(outliers) >= MIN_POSES:
        _check_camera_moved(candidates, B, T_pnp)
    data = chain_data([obs[i] for i in used], [B[i] for i in used])
    cap = {} if options.max_iterations is None else {"max_iterations": options.max_iterations}
    final = refine(data, u, free_intr, free_scale, loss="linear", **cap)
    fk = None
    fk_F = fk_excess_statistic(final, [obs[i] for i in used])
    if options.model_fk_errors and fk_F > stats.f.ppf(1.0 - FK_TEST_ALPHA, *fk_F_dofs(final, len(used))):
        jac = None
        if robot is not None and joint_positions is not None and all(joint_positions[i] is not None for i in used):
            jac = motion_jacobians(robot, [np.asarray(joint_positions[i]) for i in used], options.mode)
        fk = refine_with_fk_errors(data, final.unknowns, free_intr, free_scale, motion_jacobians=jac, **cap)
        final = fk.refined
    u = final.unknowns
    for k, i in enumerate(used):
        frames[i].used = True
        frames[i].rms_px = float(final.frame_rms_px[k])
    out_rms: list[float] = (
        frames_rms(u, [obs[i] for i in outliers], [B[i] for i in outliers]).tolist() if outliers else []
    )
    for i, rms in zip(outliers, out_rms, strict=True):
        frames[i].rms_px = rms
        frames[i].reject_reason = (
            f"outlier: chain residual {frames[i].rms_px:.1f} px vs median "
            f"{float(np.median(final.frame_rms_px)):.2f} px (image paired with the wrong robot pose?)"
        )

    names = final.param_names
    sd = np.sqrt(np.clip(np.diag(final.cov_params), 0, None))
    intr_sigma = {nm: float(sd[names.index(nm)]) for nm in INTRINSIC_NAMES if nm in names}
    scale_sigma = float(sd[names.index("board_scale")]) if "board_scale" in names else None
    K_out, dist_out = K_dist_from_vector(u.intrinsics)
    out = SolveOutcome(
        mode=options.mode,
        T_cam_in_mount=u.T_cam_in_mount,
        T_board_in_mount=u.T_board_in_mount,
        K=K_out,
        dist=dist_out,
        board_scale=u.board_scale,
        board_scale_sigma=scale_sigma,
        sigma_cam_in_mount=sigma_from_cov(final.cov_cam_in_mount),
        sigma_board_in_mount=sigma_from_cov(final.cov_board_in_mount),
        intrinsics_sigma=intr_sigma,
        refined=final,
        frames=frames,
        used=used,
        closed_form=init,
        T_board_in_cam_pnp=T_pnp,
        intrinsics_rms_px=intr_rms,
        n_markers_dropped=n_dropped,
        fk_test_F=fk_F,
        fk_sigma_pos_mm=None if fk is None else fk.sigma_fk_pos_mm,
        fk_sigma_rot_deg=None if fk is None else fk.sigma_fk_rot_deg,
        fk_sigma_joint_rad=None if fk is None else fk.sigma_fk_joint_rad,
    )
    out.warnings.extend(_warnings(out, obs, B, [np.asarray(T_hand_in_world[i]) for i in used]))
    return out


def _fit_with_outliers(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    candidates: list[int],
    u: Unknowns,
    free_scale: bool,
    reject: bool,
    max_iterations: int = MAX_ITERATIONS,
) -> tuple[Unknowns, list[int], dict[int, float]]:
    """Robust (Cauchy) solves with the frames above the outlier threshold excluded, until stable."""
    used = list(candidates)
    outliers: dict[int, float] = {}
    for _ in range(4):
        data = chain_data([obs[i] for i in used], [B[i] for i in used])
        u = refine(data, u, (), free_scale, loss="cauchy", f_scale_px=1.0, max_iterations=max_iterations).unknowns
        if not reject:
            break
        rms_all = dict(
            zip(
                candidates,
                frames_rms(u, [obs[i] for i in candidates], [B[i] for i in candidates]).tolist(),
                strict=True,
            )
        )
        thr = diagnostics.outlier_threshold_px(np.array([rms_all[i] for i in used]))
        new_out = {i: r for i, r in rms_all.items() if r > thr}
        if set(new_out) == set(outliers):
            break
        outliers = new_out
        used = [i for i in candidates if i not in outliers]
        if len(used) < MIN_POSES:
            raise SolveError(
                f"too few consistent poses: {len(outliers)} of {len(candidates)} frames disagree with the robot "
                "poses; check that each image is paired with the joint state measured at that moment"
            )
    return u, used, outliers


def _check_camera_moved(candidates: list[int], B: dict[int, Array], T_pnp: dict[int, Array]) -> None:
    """Raise CameraMovedError when a split k | k+1 gives two self-consistent groups but the whole is not."""
    n = len(candidates)
    if n < 2 * MIN_POSES:
        return

    def score(idx: list[int]) -> float:
        return handeye.chain_consistency_mm(
            handeye.best_closed_form([B[i] for i in idx], [T_pnp[i] for i in idx]),
            [B[i] for i in idx],
            [T_pnp[i] for i in idx],
        )

    whole = score(candidates)
    best: tuple[float, int, float, float] | None = None
    for k in range(MIN_POSES, n - MIN_POSES + 1):
        left, right = score(candidates[:k]), score(candidates[k:])
        if best is None or max(left, right) < best[0]:
            best = (max(left, right), k, left, right)
    if best is None:
        return
    worst_side, k, left, right = best
    if whole > 5.0 * max(worst_side, 0.2):
        a, b = candidates[k - 1], candidates[k]
        raise CameraMovedError(
            f"the camera appears to have moved between frame {a} and frame {b}: frames {candidates[0]}..{a} and "
            f"{b}..{candidates[-1]} each fit one camera pose (board position consistency {left:.1f} mm and "
            f"{right:.1f} mm) but together disagree by {whole:.1f} mm; recapture, or solve one group with "
            f"`use_frames` {candidates[0]}-{a} (or {b}-{candidates[-1]})",
            split_after=a,
        )


def _warnings(out: SolveOutcome, obs: dict, B: dict, T_used: list[Array]) -> list[str]:
    w = list(out.refined.warnings) + diagnostics.motion_report(T_used).warnings()
    spec = next(iter(obs.values())).board
    fk_pos, fk_rot = out.fk_sigma_pos_mm, out.fk_sigma_rot_deg
    if fk_pos is not None and fk_rot is not None and (fk_pos > FK_WARN_MM or fk_rot > FK_WARN_DEG):
        w.append(
            f"the robot's forward kinematics disagree with the images by ~{fk_pos:.2f} mm / "
            f"{fk_rot:.3f} deg per pose (1 sigma per axis): check the robot model, the flange/hand "
            "offset and that each image is taken after the arm settled; the solve models these errors"
        )
    if out.n_markers_dropped:
        what = "chessboard corners that disagree" if spec.kind == "charuco" else "markers whose corners disagree"
        w.append(
            f"dropped {out.n_markers_dropped} {what} with their own frame's PnP "
            "(a detection glitch: glare, blur or occlusion at a marker edge)"
        )
    if spec.kind == "charuco" and spec.square_length_m is not None:
        check_m, feature = spec.square_length_m, "a black square"
    else:
        check_m, feature = spec.marker_length_m, "a marker"
    scale_msg = diagnostics.board_scale_warning(out.board_scale, out.board_scale_sigma, check_m, feature)
    if scale_msg:
        w.append(scale_msg)
    s_cam = out.sigma_cam_in_mount
    if s_cam.pos_mm > 1.0 or s_cam.rot_deg > 0.1:
        w.append(
            f"large uncertainty of the camera pose: {s_cam.pos_mm:.2f} mm / {s_cam.rot_deg:.3f} deg "
            "(1 sigma); add poses spread over the field of view with more rotation"
        )
    outl = [f.index for f in out.frames if f.reject_reason and f.reject_reason.startswith("outlier")]
    for a, b in diagnostics.consecutive_runs(outl):
        if b > a:
            shift = _pairing_shift(out, obs, B, list(range(a, b + 1)))
            what = f"frames {a}..{b} are consecutive outliers"
            if shift:
                side = "earlier" if shift < 0 else "later"
                what += f": they match the robot pose {abs(shift)} frame(s) {side} (off-by-one pairing)"
            w.append(what + "; check the image / joint-state pairing")
    return w


def _pairing_shift(out: SolveOutcome, obs: dict, B: dict, run: list[int]) -> int | None:
    """A shift s in {-1, +1} for which image i fits robot pose i+s much better."""
    u = out.refined.unknowns
    for s in (-1, 1):
        rms = [frame_rms(u, obs[i], B[i + s]) for i in run if (i + s) in B]
        if rms and len(rms) >= len(run) - 1 and np.median(rms) < 3.0 * max(out.rms_px, 0.1):
            return s
    return None
