"""Held-out verification: predict each frame's board through the calibrated chain, compare.

No per-frame PnP enters the prediction; PnP of the frame itself is used only as
the 3D reference for the position error, split along and across the viewing ray.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal import __version__
from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.handeye import result as calibration
from exocal.handeye.gate import GROWS_CLAUSE
from exocal.schema import BoardSpec, CalibrationResult, VerifyFrame, VerifyResult
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

DEFAULT_MAX_RMS_PX = 2.0
DEFAULT_MAX_ERR_MM = 3.0


def thresholds(
    cal: CalibrationResult, max_rms_px: float | None, max_err_mm: float | None
) -> tuple[float, float, str, float | None]:
    """(max RMS [px], max 3D error [mm], where they came from, reference distance [m] or None): the given
    values, else the calibration's own gate (``verify_thresholds``), else DEFAULT_MAX_RMS_PX / _ERR_MM."""
    own = cal.verify_thresholds
    ref = own.reference_distance_m if own is not None and max_err_mm is None else None
    parts = []
    if max_rms_px is None:
        max_rms_px = own.max_rms_px if own is not None else DEFAULT_MAX_RMS_PX
    else:
        parts.append("RMS given")
    if max_err_mm is None:
        max_err_mm = own.max_err_mm if own is not None else DEFAULT_MAX_ERR_MM
    else:
        parts.append("3D error given, the same at every distance")
    if len(parts) < 2:
        basis = own.basis if own is not None else "fixed defaults (the calibration records no gate)"
        if own is not None and ref is None:  # a given mm limit does not grow with the distance: not claimed
            basis = basis.split(GROWS_CLAUSE)[0]
        parts.append(basis)
    return float(max_rms_px), float(max_err_mm), "; ".join(parts), ref


@dataclass(frozen=True)
class FrameCheck:
    frame: VerifyFrame
    predicted_px: Array | None  # (N, 2)
    observed_px: Array | None  # (N, 2)


def check_compatible(
    cal: CalibrationResult,
    image_size: Sequence[int],
    board: BoardSpec,
    mode: str,
    where: str,
    expected_board: str = "the calibrated board",
) -> None:
    """Refuse a capture that cannot be checked with this calibration: another camera mode, board or robot mode.

    ``expected_board``: what the messages call ``cal.board`` (a wrist verify: the station arm's base board)."""
    if tuple(image_size) != tuple(cal.image_size):
        raise ExocalError(
            f"{where}: camera.image_size {list(image_size)} differs from the calibration's image_size "
            f"{list(cal.image_size)}: held-out frames must come from the same camera mode"
        )
    ids = board.ids
    if list(ids) != list(cal.board.ids):
        raise ExocalError(
            f"{where}: board '{board.name}' (ids {ids[0]}..{ids[-1]}) is not {expected_board} "
            f"'{cal.board.name}' (ids {cal.board.ids[0]}..{cal.board.ids[-1]})"
        )
    differ = board_differences(board, cal.board)
    if differ:
        raise ExocalError(
            f"{where}: board '{board.name}' differs from {expected_board} '{cal.board.name}' in "
            + ", ".join(f"{k} ({a} here, {b} calibrated)" for k, a, b in differ)
            + ": held-out frames must show the board the calibration was solved with"
        )
    if mode != cal.mode:
        raise ExocalError(f"{where}: mode '{mode}' but the calibration is '{cal.mode}'")


def check_held_out(
    cal: CalibrationResult, names: Sequence[str], image_sha256: Sequence[str | None], where: str
) -> None:
    """Refuse held-out frames whose image is one the calibration was fitted on (the same file digest as a used
    frame's, where calibration.json records them): they cannot test it."""
    fitted = {f.image_sha256: f.image for f in cal.frames if f.used and f.image_sha256}
    seen = [(n, fitted[d]) for n, d in zip(names, image_sha256, strict=True) if d is not None and d in fitted]
    if seen:
        shown = ", ".join(n if n == m else f"{n} (= {m})" for n, m in seen[:3]) + (", ..." if len(seen) > 3 else "")
        raise ExocalError(
            f"{where}: {len(seen)} of its {len(names)} frames are images the calibration was fitted on ({shown}): "
            "verify needs frames the solve did not see (capture new ones, or `exocal solve --holdout N`)"
        )


def board_differences(a: BoardSpec, b: BoardSpec) -> list[tuple[str, object, object]]:
    """(field, value in ``a``, value in ``b``) of each geometry field the two boards differ in (names aside)."""
    out = []
    for k in type(a).model_fields:
        if k in ("name", "format"):
            continue
        va, vb = getattr(a, k), getattr(b, k)
        same = (
            va == vb
            if not (isinstance(va, float) and isinstance(vb, float))
            else abs(va - vb) <= 1e-9 * max(abs(va), abs(vb), 1e-12)
        )
        if not same:
            out.append((k, va, vb))
    return out


def check_frame(
    cal: CalibrationResult,
    name: str,
    obs: BoardObservation | None,
    T_hand_in_world: Array,
    max_rms_px: float,
    max_err_mm: float,
    reference_distance_m: float | None = None,
) -> FrameCheck:
    """One held-out frame. With ``reference_distance_m``, a frame farther away than it gets a 3D error
    limit scaled by its distance (3D errors of extrapolated board poses grow with the distance)."""
    if obs is None or obs.n_corners < 4:
        vf = VerifyFrame(
            image=name,
            rms_px=None,
            err_mm=None,
            along_ray_mm=None,
            across_ray_mm=None,
            rot_err_deg=None,
            n_corners=0 if obs is None else obs.n_corners,
            passed=False,
            reason="board not detected",
        )
        return FrameCheck(vf, None, None)
    pred = calibration.predict_pixels(cal, T_hand_in_world, obs.object_points_m)
    d = obs.image_points_px - pred
    rms = float(np.sqrt(np.mean(np.sum(d**2, axis=1))))
    T_board_in_cam_pred = calibration.T_board_in_cam(cal, T_hand_in_world)
    K, dist = np.asarray(cal.K), np.asarray(cal.dist)
    X = calibration.board_points(cal, obs.object_points_m)
    T_board_in_cam_pnp = pnp.solve_pnp(X, obs.image_points_px, K, dist).T_board_in_cam
    delta = T_board_in_cam_pred[:3, 3] - T_board_in_cam_pnp[:3, 3]
    ray = T_board_in_cam_pnp[:3, 3] / np.linalg.norm(T_board_in_cam_pnp[:3, 3])
    along = float(delta @ ray)
    across = float(np.linalg.norm(delta - along * ray))
    err_mm, rot_deg = se3.pose_error(T_board_in_cam_pred, T_board_in_cam_pnp)
    reasons = []
    if rms > max_rms_px:
        reasons.append(f"RMS {rms:.2f} px > {max_rms_px:.2f} px")
    limit_mm = max_err_mm
    if reference_distance_m:
        limit_mm *= max(1.0, float(np.linalg.norm(T_board_in_cam_pnp[:3, 3])) / reference_distance_m)
    if err_mm > limit_mm:
        reasons.append(f"3D error {err_mm:.2f} mm > {limit_mm:.2f} mm")
    vf = VerifyFrame(
        image=name,
        rms_px=rms,
        err_mm=err_mm,
        along_ray_mm=along * 1000.0,
        across_ray_mm=across * 1000.0,
        rot_err_deg=rot_deg,
        n_corners=obs.n_corners,
        passed=not reasons,
        reason="; ".join(reasons) or None,
        max_err_mm=limit_mm,
    )
    return FrameCheck(vf, pred, obs.image_points_px)


def summarize(checks: Sequence[FrameCheck]) -> tuple[float | None, float | None, float | None, int]:
    """(overall RMS [px], median error [mm], max error [mm], number failed)."""
    res = [c.observed_px - c.predicted_px for c in checks if c.predicted_px is not None and c.observed_px is not None]
    rms = float(np.sqrt(np.mean(np.sum(np.concatenate(res) ** 2, axis=1)))) if res else None
    errs = [c.frame.err_mm for c in checks if c.frame.err_mm is not None]
    med = float(np.median(errs)) if errs else None
    mx = float(np.max(errs)) if errs else None
    return rms, med, mx, sum(not c.frame.passed for c in checks)


@dataclass(frozen=True)
class Verification:
    """The verify.json model and the per-frame checks behind it (predicted / observed corners for pictures)."""

    result: VerifyResult
    checks: list[FrameCheck]  # same order as result.frames


def verify_frames(
    cal: CalibrationResult,
    names: Sequence[str],
    observations: Sequence[BoardObservation | None],
    T_hand_in_world: Sequence[Array],
    max_rms_px: float | None = None,
    max_err_mm: float | None = None,
    calibration_name: str = "calibration.json",
    capture_name: str = "<capture>",
) -> Verification:
    """Check every frame (``names``, ``observations``, (4, 4) ``T_hand_in_world`` [m] in step) against ``cal``.

    Passes when at least one frame was checked and none failed the ``max_rms_px`` / ``max_err_mm`` thresholds;
    a threshold left None is the calibration's own gate (:func:`thresholds`).
    """
    max_rms_px, max_err_mm, basis, ref_m = thresholds(cal, max_rms_px, max_err_mm)
    if not len(names) == len(observations) == len(T_hand_in_world):
        raise ExocalError(
            f"verify needs one observation and one hand pose per frame: got {len(names)} names, "
            f"{len(observations)} observations and {len(T_hand_in_world)} hand poses"
        )
    checks = [
        check_frame(cal, n, o, T, max_rms_px, max_err_mm, ref_m)
        for n, o, T in zip(names, observations, T_hand_in_world, strict=True)
    ]
    rms, med, mx, n_failed = summarize(checks)
    result = VerifyResult(
        exocal_version=__version__,
        calibration=calibration_name,
        capture=capture_name,
        max_rms_px=max_rms_px,
        max_err_mm=max_err_mm,
        rms_px=rms,
        median_err_mm=med,
        max_frame_err_mm=mx,
        n_frames=len(checks),
        n_failed=n_failed,
        passed=n_failed == 0 and len(checks) > 0,
        threshold_basis=basis,
        frames=[c.frame for c in checks],
    )
    return Verification(result, checks)
