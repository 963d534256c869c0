"""calibration.json (docs/formats.md): building it from a solve, and predicting through it."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np

from exocal import __version__
from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector, project_uv
from exocal.geometry.se3 import Array
from exocal.handeye import model_report
from exocal.handeye.closed_form import chain_motion
from exocal.handeye.marker_scale import printed_points
from exocal.handeye.model_candidates import Candidate
from exocal.handeye.pipeline import SolveOutcome
from exocal.schema import (
    BoardSpec,
    CalibrationResult,
    FrameResult,
    GroundTruth,
    ModelBlend,
    ModelScore,
    ModelSelection,
    PoseSigma,
)


def _m(T: Array) -> list[list[float]]:
    return np.asarray(T, dtype=np.float64).tolist()


def build_result(
    out: SolveOutcome,
    board: BoardSpec,
    image_names: Sequence[str],
    image_size: tuple[int, int],
    captured_at: str | None,
    truth: GroundTruth | None = None,
    image_sha256: Sequence[str | None] | None = None,
) -> CalibrationResult:
    """calibration.json's model of a solve; ``image_sha256``: each frame's image file digest (None: not known)."""
    e2h = out.mode == "eye_to_hand"
    # docs/formats.md names: eye_to_hand T_cam_world / T_hand_board, eye_in_hand T_cam_hand / T_world_board
    cam_field, board_field = ("T_cam_world", "T_hand_board") if e2h else ("T_cam_hand", "T_world_board")
    fields: dict[str, object] = {cam_field: _m(out.T_cam_in_mount), board_field: _m(out.T_board_in_mount)}
    if truth is not None:
        T_cam_true = truth.T_cam_in_world if e2h else truth.T_cam_in_hand
        T_board_true = truth.T_board_in_hand if e2h else truth.T_board_in_world
        if T_cam_true is not None:
            pos, rot = se3.pose_error(out.T_cam_in_mount, np.asarray(T_cam_true))
            fields[f"{cam_field}_pos_err_mm"], fields[f"{cam_field}_rot_err_deg"] = pos, rot
        if T_board_true is not None:
            fields[f"{board_field}_pos_err_mm"] = se3.pose_error(out.T_board_in_mount, np.asarray(T_board_true))[0]
        fx_true = truth.K[0][0]
        fields["fx_err_pct"] = (float(out.K[0, 0]) - fx_true) / fx_true * 100.0
    frames = [
        FrameResult(
            image=image_names[f.index],
            used=f.used,
            rms_px=f.rms_px if f.fk_corrected_rms_px is None else f.fk_corrected_rms_px,
            chain_rms_px=f.rms_px,
            n_corners=f.n_corners,
            reject_reason=f.reject_reason,
            n_markers_added=f.n_markers_added,
            image_sha256=None if image_sha256 is None else image_sha256[f.index],
        )
        for f in out.frames
    ]
    return CalibrationResult(
        exocal_version=__version__,
        mode=out.mode,  # type: ignore[arg-type]
        K=_m(out.K),
        dist=[float(v) for v in out.dist],
        image_size=image_size,
        captured_at=captured_at,
        n_poses_used=len(out.used),
        rms_reprojection_px=out.rms_px,
        rms_chain_px=out.chain_rms_px,
        board=board,
        board_scale=out.board_scale,
        board_scale_sigma=out.board_scale_sigma,
        uncertainty={
            cam_field: PoseSigma.model_validate(out.sigma_cam_in_mount.as_dict()),
            board_field: PoseSigma.model_validate(out.sigma_board_in_mount.as_dict()),
        },
        intrinsics_sigma_px=out.intrinsics_sigma or None,
        robot_fk_sigma_mm=out.fk_sigma_pos_mm,
        robot_fk_sigma_deg=out.fk_sigma_rot_deg,
        robot_fk_sigma_joint_rad=out.fk_sigma_joint_rad,
        marker_scale=out.marker_scale,
        marker_scale_sigma=out.marker_scale_sigma,
        model_selection=model_selection_record(out),
        outlier_threshold_px=None if out.outlier_rule is None else out.outlier_rule.threshold_px,
        verify_thresholds=out.verify_thresholds,
        frames=frames,
        warnings=list(out.warnings),
        **fields,  # type: ignore[arg-type]
    )


def _fk_prior(c: Candidate) -> Literal["hand_pose", "joints"] | None:
    return None if not c.fk_errors else "joints" if c.joint_prior else "hand_pose"


def model_selection_record(out: SolveOutcome) -> ModelSelection | None:
    """calibration.json's record of the candidate models and their held-out scores."""
    sel = out.selection
    if sel is None:
        return None
    return ModelSelection(
        n_folds=sel.n_folds,
        summary=model_report.summary(sel, out.used, out.selection_frames),
        candidates=[
            ModelScore(
                robot="fk_errors" if s.candidate.fk_errors else "rigid",
                fk_prior=_fk_prior(s.candidate),
                intrinsics=s.candidate.intrinsics,
                board_scale="free" if s.candidate.free_scale else "fixed",
                heldout_rms_px=float(s.heldout_rms_px) if np.isfinite(s.heldout_rms_px) else None,
                in_sample_rms_px=s.in_sample_rms_px,
                in_sample_chain_rms_px=s.in_sample_chain_rms_px,
                chosen=s.candidate == sel.chosen,
            )
            for s in sel.scores
        ],
        blend=None
        if (b := sel.blend) is None
        else ModelBlend(
            intrinsics=b.rigid.intrinsics,
            board_scale="free" if b.rigid.free_scale else "fixed",
            fk_prior=_fk_prior(b.fk),
            fk_errors_weight=b.fk_weight,
            heldout_rms_px=b.heldout_rms_px,
            weights_tried=[t[0] for t in b.tried],
            heldout_rms_px_tried=[t[1] for t in b.tried],
        ),
    )


def sim_errors(cal: CalibrationResult) -> tuple[float | None, float | None, float | None]:
    """(camera position [mm], camera rotation [deg], board position [mm]) errors vs the simulator's truth,
    read from the mode's fields (None on real data)."""
    if cal.mode == "eye_to_hand":
        return cal.T_cam_world_pos_err_mm, cal.T_cam_world_rot_err_deg, cal.T_hand_board_pos_err_mm
    return cal.T_cam_hand_pos_err_mm, cal.T_cam_hand_rot_err_deg, cal.T_world_board_pos_err_mm


def poses_in_mounts(cal: CalibrationResult) -> tuple[Array, Array]:
    """(T_cam_in_mount, T_board_in_mount) of a result: camera and board in the frames they are fixed to
    (eye_to_hand: world and hand; eye_in_hand: hand and world)."""
    if cal.mode == "eye_to_hand":
        return np.asarray(cal.T_cam_world), np.asarray(cal.T_hand_board)
    return np.asarray(cal.T_cam_hand), np.asarray(cal.T_world_board)


def T_board_in_cam(cal: CalibrationResult, T_hand_in_world: Array) -> Array:
    """Board pose in the camera predicted through the calibrated chain for one robot pose."""
    T_cam_in_mount, T_board_in_mount = poses_in_mounts(cal)
    B = chain_motion(T_hand_in_world, cal.mode)
    return se3.invert(T_cam_in_mount) @ B @ T_board_in_mount


def board_points(cal: CalibrationResult, object_points_m: Array) -> Array:
    """(N, 3) [m] spec board points as printed: the measured marker size (grid marker corners), the print scale."""
    return printed_points(object_points_m, cal.board.kind, cal.marker_scale, cal.board_scale)


def predict_pixels(cal: CalibrationResult, T_hand_in_world: Array, object_points_m: Array) -> Array:
    """(N, 2) [px] predicted corners of board points (spec size; printed as :func:`board_points`)."""
    T = T_board_in_cam(cal, T_hand_in_world)
    P = se3.transform_points(T, board_points(cal, object_points_m))
    return project_uv(P, intrinsics_vector(cal.K, cal.dist))
