"""calibration.json (docs/formats.md): building it from a solve, and predicting through it."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from exocal import __version__
from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector, project_camera_points
from exocal.geometry.se3 import Array
from exocal.handeye.pipeline import SolveOutcome
from exocal.schema import BoardSpec, CalibrationResult, FrameResult, GroundTruth, PoseSigma


def _m(T: Array) -> list[list[float]]:
    return np.asarray(T, dtype=np.float64).tolist()


def build_result(
    out: SolveOutcome,
    board: BoardSpec,
    image_names: Sequence[str],
    image_size: tuple[int, int],
    captured_at: str | None,
    truth: GroundTruth | None = None,
) -> CalibrationResult:
    e2h = out.mode == "eye_to_hand"
    A, C = ("T_cam_world", "T_hand_board") if e2h else ("T_cam_hand", "T_world_board")
    fields: dict[str, object] = {A: _m(out.T_A), C: _m(out.T_C)}
    if truth is not None:
        T_A_true = truth.T_cam_in_world if e2h else truth.T_cam_in_hand
        T_C_true = truth.T_board_in_hand if e2h else truth.T_board_in_world
        if T_A_true is not None:
            pos, rot = se3.pose_error(out.T_A, np.asarray(T_A_true))
            fields["T_cam_world_pos_err_mm"], fields["T_cam_world_rot_err_deg"] = pos, rot
        if T_C_true is not None:
            fields["T_hand_board_pos_err_mm"] = se3.pose_error(out.T_C, np.asarray(T_C_true))[0]
        fx_true = truth.K[0][0]
        fields["fx_err_pct"] = (float(out.K[0, 0]) - fx_true) / fx_true * 100.0
    frames = [
        FrameResult(
            image=image_names[f.index],
            used=f.used,
            rms_px=f.rms_px,
            n_corners=f.n_corners,
            reject_reason=f.reject_reason,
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
        board=board,
        board_scale=out.board_scale,
        board_scale_sigma=out.board_scale_sigma,
        uncertainty={
            A: PoseSigma.model_validate(out.sigma_A.as_dict()),
            C: PoseSigma.model_validate(out.sigma_C.as_dict()),
        },
        intrinsics_sigma_px=out.intrinsics_sigma or None,
        robot_fk_sigma_mm=out.fk_sigma_pos_mm,
        robot_fk_sigma_deg=out.fk_sigma_rot_deg,
        robot_fk_sigma_joint_rad=out.fk_sigma_joint_rad,
        frames=frames,
        warnings=list(out.warnings),
        **fields,  # type: ignore[arg-type]
    )


def chain_transforms(cal: CalibrationResult) -> tuple[Array, Array]:
    """(A, C) of :mod:`exocal.handeye` from a result: camera and board in their fixed frames."""
    if cal.mode == "eye_to_hand":
        return np.asarray(cal.T_cam_world), np.asarray(cal.T_hand_board)
    return np.asarray(cal.T_cam_hand), np.asarray(cal.T_world_board)


def T_board_in_cam(cal: CalibrationResult, T_hand_in_world: Array) -> Array:
    """Board pose in the camera predicted through the calibrated chain for one robot pose."""
    A, C = chain_transforms(cal)
    B = T_hand_in_world if cal.mode == "eye_to_hand" else se3.invert(T_hand_in_world)
    return se3.invert(A) @ B @ C


def predict_pixels(cal: CalibrationResult, T_hand_in_world: Array, object_points_m: Array) -> Array:
    """(N, 2) [px] predicted corners of board points (spec size, scaled by ``board_scale``)."""
    T = T_board_in_cam(cal, T_hand_in_world)
    P = se3.transform_points(T, cal.board_scale * np.asarray(object_points_m))
    return project_camera_points(P, intrinsics_vector(cal.K, cal.dist)).uv_px
