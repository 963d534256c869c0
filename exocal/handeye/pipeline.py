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
from exocal.geometry import se3
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.projection import INTRINSIC_NAMES, K_dist_from_vector, intrinsics_vector
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye import diagnostics, gate, model_selection, outliers
from exocal.handeye.chain import ChainData, ChainModel, RefineResult, Unknowns, refine
from exocal.handeye.fk_errors import fk_excess_statistic, fk_F_dofs, motion_jacobians
from exocal.handeye.model_selection import Candidate, Selection
from exocal.handeye.outliers import OutlierRule
from exocal.schema import VerifyThresholds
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
    # None in the next four: chosen by held-out prediction (exocal.handeye.model_selection)
    fix_intrinsics: bool | None = None  # True: keep K_hint; False: refine it
    dist_model: str | None = None  # distortion model of refined intrinsics (intrinsics.DIST_MODELS)
    model_fk_errors: bool | None = None  # per-pose robot FK deviations (True) or the rigid chain (False)
    estimate_board_scale: bool = False  # True: the print scale is free (else chosen, unless fixed below)
    board_scale: float | None = None  # fixed measured scale
    assume_exact_board: bool = False  # fixed at 1
    min_corners: int = 8
    use_frames: Sequence[int] | None = None
    reject_outliers: bool = True
    force: bool = False  # return an unusable solve (with a warning) instead of raising


@dataclass
class FrameOutcome:
    index: int
    n_corners: int
    used: bool
    rms_px: float | None = None
    pnp_rms_px: float | None = None
    reject_reason: str | None = None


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
    model: Candidate | None = None  # the model of the final fit
    selection: Selection | None = None  # held-out scores of the candidates (None: too few frames or one model)
    outlier_rule: OutlierRule | None = None
    verify_thresholds: VerifyThresholds | None = None  # the default gate of verify for this calibration
    warnings: list[str] = field(default_factory=list)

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

    The model (rigid chain or per-pose FK errors, given or refined intrinsics, free or
    fixed print scale) is chosen by k-fold held-out prediction among those the options
    leave open (:mod:`exocal.handeye.model_selection`). ``joint_positions`` (per frame,
    [rad]) and ``robot``, when given, shape the prior of the robot FK errors in joint space.
    """
    n = len(observations)
    frames = [FrameOutcome(i, 0 if o is None else o.n_corners, False) for i, o in enumerate(observations)]
    allowed = set(range(n)) if options.use_frames is None else set(options.use_frames)
    candidates: list[int] = []
    for f, o in zip(frames, observations, strict=True):
        if f.index not in allowed:
            f.reject_reason = "excluded by --use-frames"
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
    K, dist, intr_rms = _initial_intrinsics(obs, candidates, image_size, options)
    T_pnp, n_dropped = _pnp_and_glitches(obs, candidates, K, dist, frames)
    B = {i: handeye.chain_motion(np.asarray(T_hand_in_world[i]), options.mode) for i in candidates}
    init_frames = spread(candidates)
    init = handeye.best_closed_form([B[i] for i in init_frames], [T_pnp[i] for i in init_frames])
    scale_choice = _scale_choice(options)
    scale0 = 1.0 if options.board_scale is None else float(options.board_scale)
    u = Unknowns(init.T_cam_in_mount, init.T_board_in_mount, intrinsics_vector(K, dist), scale0)
    pnp_rms = [frames[i].pnp_rms_px or 0.0 for i in candidates]
    warnings: list[str] = []
    try:
        u, used, _ = _fit_with_outliers(obs, B, candidates, u, scale_choice is not False, options.reject_outliers)
    except SolveError:
        _check_camera_moved(candidates, B, T_pnp)
        _check_pairing(obs, B, candidates, T_pnp, u.intrinsics, options, warnings)
        raise
    prelim_rms = float(np.sqrt(np.mean(frames_rms(u, [obs[i] for i in used], [B[i] for i in used]) ** 2)))
    if len(used) < len(candidates) // 2 or outliers.unusable_reason(prelim_rms, pnp_rms, 0.0, 0.0):
        _check_camera_moved(candidates, B, T_pnp)
        _check_pairing(obs, B, candidates, T_pnp, u.intrinsics, options, warnings)
    elif len(candidates) - len(used) >= MIN_POSES:
        _check_camera_moved(candidates, B, T_pnp)

    jac_all = None
    if robot is not None and joint_positions is not None and all(joint_positions[i] is not None for i in candidates):
        jac_all = {
            i: j
            for i, j in zip(
                candidates,
                motion_jacobians(robot, [np.asarray(joint_positions[i]) for i in candidates], options.mode),
                strict=True,
            )
        }
    base, fk_choices = model_selection.candidates(
        options.K_hint is not None, options.fix_intrinsics, options.dist_model, options.model_fk_errors, scale_choice
    )
    selection, chosen, fitted, fk_F = _select(obs, B, used, u, base, fk_choices, jac_all, scale0)
    # the outlier verdict under the chosen model, over every usable frame; refit once if it changes
    rms_all = frames_rms(fitted.refined.unknowns, [obs[i] for i in candidates], [B[i] for i in candidates])
    rule = outliers.outlier_rule(rms_all) if options.reject_outliers else None
    new_used = [i for i, r in zip(candidates, rms_all, strict=True) if rule is None or r <= rule.threshold_px]
    if new_used != used and len(new_used) >= MIN_POSES:
        used = new_used
        data = chain_data([obs[i] for i in used], [B[i] for i in used])
        jac = None if jac_all is None else np.stack([jac_all[i] for i in used])
        fitted = model_selection.fit(data, fitted.refined.unknowns, chosen, jac if chosen.fk_errors else None)
        rms_all = frames_rms(fitted.refined.unknowns, [obs[i] for i in candidates], [B[i] for i in candidates])
    final, fk = fitted.refined, fitted.fk
    u = final.unknowns
    for i, r in zip(candidates, rms_all, strict=True):
        frames[i].rms_px = float(r)
        if i in used:
            frames[i].used = True
        elif rule is not None:
            frames[i].reject_reason = rule.reason(float(r))
    for k, i in enumerate(used):
        frames[i].rms_px = float(final.frame_rms_px[k])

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
        model=chosen,
        selection=selection,
        outlier_rule=rule,
    )
    out.verify_thresholds = _gate(out, obs, B)
    out.warnings.extend(warnings)
    out.warnings.extend(_warnings(out, obs, B, [np.asarray(T_hand_in_world[i]) for i in used]))
    if selection is not None:
        has_dist = options.dist_hint is not None and bool(np.any(np.asarray(options.dist_hint) != 0))
        k_msg = model_selection.given_K_warning(selection, has_dist)
        out.warnings.extend([k_msg] if k_msg else [])
    s_cam = out.sigma_cam_in_mount
    reason = outliers.unusable_reason(out.rms_px, pnp_rms, s_cam.pos_mm, s_cam.rot_deg)
    if reason:
        if not options.force:
            raise outliers.UnusableSolveError(reason + "; nothing written (force writes it anyway)")
        out.warnings.append(reason + " (written because forced)")
    return out


def _gate(out: SolveOutcome, obs: dict[int, BoardObservation], B: dict[int, Array]) -> VerifyThresholds:
    """Verify's default thresholds from the in-sample frames under the final model (see exocal.handeye.gate).

    The propagated 1-sigma is the RMS over the used corners of the predicted-pixel sigma, ``diag(J cov J^T)``
    with the solve's parameter covariance (so camera, board and intrinsics correlations are kept)."""
    u = out.refined.unknowns
    errs, dists = [], []
    for i in out.used:
        o = obs[i]
        T_pred = se3.invert(u.T_cam_in_mount) @ B[i] @ u.T_board_in_mount
        T_meas = pnp.solve_pnp(u.board_scale * o.object_points_m, o.image_points_px, out.K, out.dist).T_board_in_cam
        errs.append(se3.pose_error(T_pred, T_meas)[0])
        dists.append(float(np.linalg.norm(T_meas[:3, 3])))
    c = out.model
    free_intr, free_scale = (c.free_intrinsics, c.free_scale) if c is not None else ((), False)
    m = ChainModel(chain_data([obs[i] for i in out.used], [B[i] for i in out.used]), u, free_intr, free_scale)
    J = m.jacobian(m.x0())
    cov = out.refined.cov_params
    sigma_px = 0.0
    if cov.shape == (J.shape[1], J.shape[1]):
        var = np.einsum("ij,jk,ik->i", J, cov, J)
        sigma_px = float(np.sqrt(max(2.0 * float(np.mean(var)), 0.0)))
    rms = [out.frames[i].rms_px or 0.0 for i in out.used]
    return gate.default_thresholds(rms, errs, sigma_px, float(np.median(dists)), float(out.K[0, 0]))


def _scale_choice(options: SolveOptions) -> bool | None:
    """Board scale free (True), fixed (False) or chosen by held-out prediction (None)."""
    if options.board_scale is not None or options.assume_exact_board:
        return False
    return True if options.estimate_board_scale else None


def _initial_intrinsics(
    obs: dict[int, BoardObservation], candidates: list[int], image_size: tuple[int, int], options: SolveOptions
) -> tuple[Array, Array, float | None]:
    """(K, dist, calibration RMS or None): the given K, else calibrateCamera over spread frames."""
    if options.K_hint is not None:
        dist = np.zeros(5) if options.dist_hint is None else np.asarray(options.dist_hint, dtype=np.float64)
        return np.asarray(options.K_hint, dtype=np.float64), dist, None
    if options.fix_intrinsics:
        raise SolveError("--fix-intrinsics needs K in capture.json camera.K (or an intrinsics file)")
    views = spread(candidates)
    fit = intrinsics.calibrate(
        [obs[i].object_points_m for i in views],
        [obs[i].image_points_px for i in views],
        image_size,
        options.dist_model or "full",
        None,
    )
    return fit.K, fit.dist, fit.rms_px


def _pnp_and_glitches(
    obs: dict[int, BoardObservation], candidates: list[int], K: Array, dist: Array, frames: list[FrameOutcome]
) -> tuple[dict[int, Array], int]:
    """Per-frame PnP; markers whose corners disagree with their own frame's PnP are dropped (in ``obs``)."""
    pnp_res = {
        i: pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, K, dist, covariance=False) for i in candidates
    }
    norms = np.concatenate([np.linalg.norm(r.residuals_px, axis=1) for r in pnp_res.values()])
    thr = max(MARKER_OUTLIER_FACTOR * float(np.median(norms)), MARKER_OUTLIER_MIN_PX)
    n_dropped = 0
    T_pnp: dict[int, Array] = {}
    for i in candidates:
        r = pnp_res[i]
        bad = np.linalg.norm(r.residuals_px, axis=1).reshape(-1, 4).max(axis=1) > thr
        if bad.any() and (~bad).sum() >= MIN_MARKERS_KEPT:
            keep = np.repeat(~bad, 4)
            o = obs[i]
            obs[i] = BoardObservation(
                o.board, o.ids[~bad], o.object_points_m[keep], o.image_points_px[keep], o.marker_px
            )
            frames[i].n_corners = obs[i].n_corners
            n_dropped += int(bad.sum())
            r = pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, K, dist, covariance=False)
        T_pnp[i] = r.T_board_in_cam
        frames[i].pnp_rms_px = r.rms_px
    return T_pnp, n_dropped


def _select(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    used: list[int],
    u: Unknowns,
    base: list[Candidate],
    fk_choices: list[bool],
    jac_all: dict[int, Array] | None,
    fixed_scale: float,
) -> tuple[Selection | None, Candidate, model_selection.Fit, float | None]:
    """(selection or None, chosen model, its fit, F statistic of the FK test or None)."""
    data = chain_data([obs[i] for i in used], [B[i] for i in used])
    jac = None if jac_all is None else np.stack([jac_all[i] for i in used])
    if len(used) >= model_selection.MIN_FRAMES and (len(base) > 1 or len(fk_choices) > 1):
        selection, fitted = model_selection.select(data, u, base, fk_choices, jac, fixed_scale=fixed_scale)
        return selection, selection.chosen, fitted, fk_excess_statistic(fitted.refined, [obs[i] for i in used])
    # too few frames to compare models by folds: the first allowed model, FK errors by an F test
    c = next((b for b in base if b.intrinsics != model_selection.GIVEN or len(base) == 1), base[0])
    if len(fk_choices) == 1 and fk_choices[0]:
        c = Candidate(True, c.intrinsics, c.free_scale)
    fitted = model_selection.fit(data, u, c, jac if c.fk_errors else None, fixed_scale)
    fk_F = fk_excess_statistic(fitted.refined, [obs[i] for i in used])
    if (
        not c.fk_errors
        and len(fk_choices) > 1
        and fk_F > stats.f.ppf(1.0 - FK_TEST_ALPHA, *fk_F_dofs(fitted.refined, len(used)))
    ):
        c = Candidate(True, c.intrinsics, c.free_scale)
        fitted = model_selection.fit(data, fitted.refined.unknowns, c, jac)
    return None, c, fitted, fk_F


def _check_pairing(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    candidates: list[int],
    T_pnp: dict[int, Array],
    intr: Array,
    options: SolveOptions,
    warnings: list[str],
) -> None:
    """Raise PairingShiftError (a warning when forced) when a whole-capture shift of the pairing fits far better."""
    pos = {i: k for k, i in enumerate(candidates)}

    def fit_rms(pairs: list[tuple[int, int]]) -> float:
        p = [(i, j) for i, j in pairs if i in pos and j in pos]
        if len(p) < MIN_POSES:
            return float("inf")
        o = [obs[i] for i, _ in p]
        b = [B[j] for _, j in p]
        try:
            est = handeye.best_closed_form(b, [T_pnp[i] for i, _ in p])
            u0 = Unknowns(est.T_cam_in_mount, est.T_board_in_mount, intr, 1.0)
            u1 = refine(chain_data(o, b), u0, (), False, loss="cauchy", f_scale_px=1.0).unknowns
        except SolveError:
            return float("inf")
        return float(np.median(frames_rms(u1, o, b)))

    bad_rms_px = fit_rms([(i, i) for i in candidates])
    shift = outliers.pairing_shift(
        len(candidates), lambda pr: fit_rms([(candidates[a], candidates[b]) for a, b in pr]), bad_rms_px
    )
    if shift is None:
        return
    msg = outliers.shift_message(shift, bad_rms_px)
    if not options.force:
        raise outliers.PairingShiftError(msg + "; nothing written (force solves the pairing as recorded)")
    warnings.append(msg)


def _fit_with_outliers(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    candidates: list[int],
    u: Unknowns,
    free_scale: bool,
    reject: bool,
) -> tuple[Unknowns, list[int], dict[int, float]]:
    """Robust (Cauchy) solves with the frames above the outlier threshold excluded, until stable."""
    used = list(candidates)
    rejected: dict[int, float] = {}
    for _ in range(4):
        data = chain_data([obs[i] for i in used], [B[i] for i in used])
        u = refine(data, u, (), free_scale, loss="cauchy", f_scale_px=1.0).unknowns
        if not reject:
            break
        rms_all = dict(
            zip(
                candidates,
                frames_rms(u, [obs[i] for i in candidates], [B[i] for i in candidates]).tolist(),
                strict=True,
            )
        )
        thr = outliers.outlier_rule(np.array([rms_all[i] for i in used])).threshold_px
        new_out = {i: r for i, r in rms_all.items() if r > thr}
        if set(new_out) == set(rejected):
            break
        rejected = new_out
        used = [i for i in candidates if i not in rejected]
        if len(used) < MIN_POSES:
            raise SolveError(
                f"too few consistent poses: {len(rejected)} of {len(candidates)} frames disagree with the robot "
                "poses; check that each image is paired with the joint state measured at that moment"
            )
    return u, used, rejected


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
            f"--use-frames {candidates[0]}-{a} (or {b}-{candidates[-1]})",
            split_after=a,
        )


def _warnings(out: SolveOutcome, obs: dict, B: dict, T_used: list[Array]) -> list[str]:
    w = diagnostics.motion_report(T_used).warnings()
    spec = next(iter(obs.values())).board
    fk_pos, fk_rot = out.fk_sigma_pos_mm, out.fk_sigma_rot_deg
    if fk_pos is not None and fk_rot is not None and (fk_pos > FK_WARN_MM or fk_rot > FK_WARN_DEG):
        w.append(
            f"the robot's forward kinematics disagree with the images by ~{fk_pos:.2f} mm / "
            f"{fk_rot:.3f} deg per pose (1 sigma per axis): check the robot model, the flange/hand "
            "offset and that each image is taken after the arm settled; the solve models these errors"
        )
    if out.n_markers_dropped:
        w.append(
            f"dropped {out.n_markers_dropped} markers whose corners disagree with their own frame's PnP "
            "(a detection glitch: glare, blur or occlusion at a marker edge)"
        )
    scale_msg = diagnostics.board_scale_warning(out.board_scale, out.board_scale_sigma, spec.marker_length_m)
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
