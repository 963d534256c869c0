"""The hand-eye pipeline after detection: intrinsics, PnP, closed form, joint solve, outliers.

Pure: takes per-frame board observations and robot poses, returns a
:class:`SolveOutcome` with residual statistics and uncertainty.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from exocal.errors import SolveError
from exocal.estimation.uncertainty import sigma_from_cov
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.projection import INTRINSIC_NAMES, K_dist_from_vector, intrinsics_vector
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye import (
    diagnostics,
    gate,
    marker_scale,
    mistakes,
    model_candidates,
    model_fit,
    model_report,
    model_selection,
    outliers,
)
from exocal.handeye.chain import Unknowns
from exocal.handeye.fk_errors import motion_jacobians
from exocal.handeye.frames import EXCLUDED
from exocal.handeye.observations import (
    chain_data,
    frames_rms,
    initial_intrinsics,
    pnp_and_glitches,
    spread,
)
from exocal.handeye.outcome import FrameOutcome, SolveOptions, SolveOutcome
from exocal.vision.detect import BoardObservation

__all__ = ["FrameOutcome", "SolveOptions", "SolveOutcome", "solve_chain"]

MIN_POSES = 3
#: Warn when the estimated per-pose FK error exceeds these (1 sigma per axis).
FK_WARN_MM = 0.5
FK_WARN_DEG = 0.05
#: Significance level of the test for robot FK errors (rigid chain vs free per-frame board poses).
FK_TEST_ALPHA = 1e-3
#: The robust pre-fit (start and gross outliers) refines fx, fy, cx, cy, k1, k2 unless the intrinsics are fixed:
#: under a given K without distortion it rejected 4 of the ABB capture's 16 frames that every refined-K model
#: keeps, and the model selection was then scored on the other 12.
PREFIT_FREE_INTRINSICS = (0, 1, 2, 3, 4, 5)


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
    frames = [
        FrameOutcome(i, 0 if o is None else o.n_corners, False, n_markers_added=0 if o is None else o.n_markers_added)
        for i, o in enumerate(observations)
    ]
    allowed = set(range(n)) if options.use_frames is None else set(options.use_frames)
    candidates: list[int] = []
    for f, o in zip(frames, observations, strict=True):
        if f.index not in allowed:
            f.reject_reason = EXCLUDED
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
    K, dist, intr_rms = initial_intrinsics(
        obs, candidates, image_size, options.K_hint, options.dist_hint, options.fix_intrinsics, options.dist_model
    )
    T_pnp, pnp_rms_of, n_dropped = pnp_and_glitches(obs, candidates, K, dist)
    m_scale = marker_scale.estimate([obs[i] for i in candidates], K, dist) if options.estimate_marker_scale else None
    if m_scale is not None and m_scale.significant:  # solve with the measured marker size
        for i in candidates:
            o = obs[i]
            obs[i] = dataclasses.replace(
                o, object_points_m=marker_scale.rescale_markers(o.object_points_m, m_scale.ratio)
            )
        T_pnp, pnp_rms_of, _ = pnp_and_glitches(obs, candidates, K, dist)
    for i in candidates:
        frames[i].n_corners, frames[i].pnp_rms_px = obs[i].n_corners, pnp_rms_of[i]
    B = {i: handeye.chain_motion(np.asarray(T_hand_in_world[i]), options.mode) for i in candidates}
    init_frames = spread(candidates)
    init = handeye.best_closed_form([B[i] for i in init_frames], [T_pnp[i] for i in init_frames])
    scale_choice = _scale_choice(options)
    scale0 = 1.0 if options.board_scale is None else float(options.board_scale)
    intr0 = intrinsics_vector(K, dist)  # the K the PnP poses used: the pairing check keeps it (a mis-paired
    # pre-fit that frees the intrinsics bends them to the wrong pairs)
    u = Unknowns(init.T_cam_in_mount, init.T_board_in_mount, intr0, scale0)
    pnp_rms = [frames[i].pnp_rms_px or 0.0 for i in candidates]
    warnings: list[str] = []
    try:
        u, used, _ = outliers.fit_excluding_outliers(
            obs,
            B,
            candidates,
            u,
            scale_choice is not False,
            options.reject_outliers,
            free_intrinsics=() if options.fix_intrinsics else PREFIT_FREE_INTRINSICS,
        )
    except SolveError:
        mistakes.check_camera_moved(candidates, B, T_pnp)
        mistakes.check_pairing(obs, B, candidates, T_pnp, intr0, options.force, warnings)
        raise
    prelim_rms = float(np.sqrt(np.mean(frames_rms(u, [obs[i] for i in used], [B[i] for i in used]) ** 2)))
    if len(used) < len(candidates) // 2 or outliers.unusable_reason(prelim_rms, pnp_rms, 0.0, 0.0):
        mistakes.check_camera_moved(candidates, B, T_pnp)
        mistakes.check_pairing(obs, B, candidates, T_pnp, intr0, options.force, warnings)
    elif len(candidates) - len(used) >= MIN_POSES:
        mistakes.check_camera_moved(candidates, B, T_pnp)
    hopeless = outliers.hopeless_reason(prelim_rms, pnp_rms)
    if hopeless and not options.force:  # no candidate model can bring this down to the limit: skip the selection
        raise outliers.UnusableSolveError(hopeless + "; nothing written (`force` writes it anyway)")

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
    if options.fk_prior is not None and options.model_fk_errors is False:
        raise SolveError(
            f"`fk_prior` {options.fk_prior!r} is the FK-error model's prior; `model_fk_errors` False (--rigid-robot) "
            "forces the rigid chain: give one of them"
        )
    priors = model_candidates.fk_priors(options.fk_prior, jac_all is not None)
    base, fk_choices = model_candidates.candidates(
        options.K_hint is not None, options.fix_intrinsics, options.dist_model, options.model_fk_errors, scale_choice
    )
    # the candidates start from the pre-fit's poses and the given (or initial) intrinsics: a "given K" candidate
    # keeps them, the refined ones refine them as before
    u = Unknowns(u.T_cam_in_mount, u.T_board_in_mount, intrinsics_vector(K, dist), u.board_scale)
    selection, chosen, fitted, fk_F = model_selection.select_or_test(
        obs, B, used, u, base, fk_choices, jac_all, scale0, options.max_iterations, priors
    )
    scored = list(used)
    # the outlier verdict under the chosen model, over every usable frame; refit once if it changes
    rms_all = frames_rms(fitted.refined.unknowns, [obs[i] for i in candidates], [B[i] for i in candidates])
    rule = outliers.outlier_rule(rms_all) if options.reject_outliers else None
    new_used = [i for i, r in zip(candidates, rms_all, strict=True) if rule is None or r <= rule.threshold_px]
    verdict_rms = dict(zip(candidates, rms_all.tolist(), strict=True))  # what a reject reason quotes
    if new_used != used and len(new_used) >= MIN_POSES:
        used = new_used
        data = chain_data([obs[i] for i in used], [B[i] for i in used])
        jac = None if jac_all is None else np.stack([jac_all[i] for i in used])
        fitted = model_fit.refit(data, fitted, chosen, jac, scale0, options.max_iterations)
        rms_all = frames_rms(fitted.refined.unknowns, [obs[i] for i in candidates], [B[i] for i in candidates])
    final, fk = fitted.refined, fitted.fk
    u = final.unknowns
    no_distortion = chosen.intrinsics == model_candidates.GIVEN and not np.any(u.intrinsics[4:])
    for i, r in zip(candidates, rms_all, strict=True):
        frames[i].rms_px = float(r)
        if i in used:
            frames[i].used = True
        elif rule is not None and verdict_rms[i] <= rule.threshold_px:
            # rejected by the pre-fit and kept out: the chosen model's check would leave < MIN_POSES frames
            frames[i].reject_reason = outliers.prefit_reason(float(verdict_rms[i]), rule, MIN_POSES)
        elif rule is not None:  # the residual the verdict was made on, not the refit's prediction of the frame
            frames[i].reject_reason = rule.reason(float(verdict_rms[i]), outliers.likely_cause(no_distortion))
    for k, i in enumerate(used):
        frames[i].rms_px = float(final.frame_rms_px[k])
        if fk is not None:
            frames[i].fk_corrected_rms_px = float(fk.corrected_frame_rms_px[k])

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
        selection_frames=scored,
        outlier_rule=rule,
        fk_corrected_rms_px=None if fk is None else fk.corrected_rms_px,
    )
    used_obs, used_B = [obs[i] for i in used], [B[i] for i in used]
    out.verify_thresholds = gate.gate_of_solve(final, chosen, used_obs, used_B, [frames[i].rms_px or 0.0 for i in used])
    if m_scale is not None and m_scale.significant:
        out.marker_scale, out.marker_scale_sigma = m_scale.ratio, m_scale.sigma
    if m_scale is not None and m_scale.misprint:  # beyond what the detector's edge bias explains
        b = used_obs[0].board
        warnings.append(marker_scale.warning(m_scale, b.marker_length_m, b.marker_separation_m or 0.0, out.board_scale))
    out.warnings.extend(warnings)
    out.warnings.extend(_warnings(out, obs, B, [np.asarray(T_hand_in_world[i]) for i in used]))
    if selection is not None:
        has_dist = options.dist_hint is not None and bool(np.any(np.asarray(options.dist_hint) != 0))
        k_msg = model_report.given_K_warning(selection, has_dist, options.K_hint, out.K)
        out.warnings.extend([k_msg] if k_msg else [])
    poor = outliers.poor_fit_warning(out.chain_rms_px, pnp_rms, options.fix_intrinsics is True)
    s_cam = out.sigma_cam_in_mount
    reason = outliers.unusable_reason(out.chain_rms_px, pnp_rms, s_cam.pos_mm, s_cam.rot_deg)
    out.warnings.extend([poor] if poor and not reason else [])
    if reason:
        if not options.force:
            raise outliers.UnusableSolveError(reason + "; nothing written (`force` writes it anyway)")
        out.warnings.append(reason + " (written because forced)")
    return out


def _scale_choice(options: SolveOptions) -> bool | None:
    """Board scale free (True), fixed (False) or chosen by held-out prediction (None)."""
    if options.board_scale is not None or options.assume_exact_board:
        return False
    return True if options.estimate_board_scale else None


def _warnings(out: SolveOutcome, obs: dict, B: dict, T_used: list[Array]) -> list[str]:
    w = list(out.refined.warnings) + diagnostics.motion_report(T_used).warnings()
    spec = next(iter(obs.values())).board
    fk_pos, fk_rot = out.fk_sigma_pos_mm, out.fk_sigma_rot_deg
    if fk_pos is not None and fk_rot is not None and (fk_pos > FK_WARN_MM or fk_rot > FK_WARN_DEG):
        w.append(
            f"the robot's forward kinematics disagree with the images by ~{fk_pos:.2f} mm / "
            f"{fk_rot:.3f} deg per pose (1 sigma per axis): check the robot model, the flange/hand "
            "offset and that each image is taken after the arm settled; the solve models these errors"
            + (f" (blended with the rigid chain at FK weight {out.fk_weight:.2f})" if out.fk_weight is not None else "")
        )
    if out.n_markers_dropped:
        one = out.n_markers_dropped == 1
        if spec.kind == "charuco":
            what = "chessboard corner that disagrees" if one else "chessboard corners that disagree"
        else:
            what = "marker whose corners disagree" if one else "markers whose corners disagree"
        w.append(
            f"dropped {out.n_markers_dropped} {what} with {'its' if one else 'their'} own frame's PnP "
            "(a detection glitch: glare, blur or occlusion at a marker edge, or a small marker seen steeply)"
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
            shift = mistakes.run_pairing_shift(out.refined.unknowns, out.chain_rms_px, obs, B, list(range(a, b + 1)))
            what = f"frames {a}..{b} are consecutive outliers"
            if shift:
                side = "earlier" if shift < 0 else "later"
                what += f": they match the robot pose {abs(shift)} frame(s) {side} (off-by-one pairing)"
            w.append(what + "; check the image / joint-state pairing")
    return w
