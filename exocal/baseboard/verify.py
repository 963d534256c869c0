"""Verification of base-board results: the chains `exocal verify` checks besides hand-eye results.

* Wrist verify: an eye-in-hand calibration checked against an arm's base board
  (``T_board_in_cam = inv(T_cam_in_hand) @ inv(T_hand_in_base) @ T_board_in_base``).
* Scene camera from ``pool_pnp.json`` / ``bimanual.json``: a static camera and a
  static base board, ``T_board_in_cam = inv(T_cam_in_base) @ T_board_in_base``,
  expressed as an eye-to-hand chain whose hand never moves (``T_hand_in_world = I``).
"""

from __future__ import annotations

from pathlib import Path

from exocal import __version__, boards
from exocal.baseboard.station import load_station
from exocal.errors import ExocalError, InputFileError
from exocal.schema import CalibrationResult, PoolPnpResult, PoseSigma


def base_board_calibration(cal: CalibrationResult, station_path: Path, arm: str) -> CalibrationResult:
    """The eye-in-hand chain with its board replaced by the arm's base board at its station pose."""
    if cal.mode != "eye_in_hand":
        raise ExocalError(f"wrist verify needs an eye_in_hand calibration (T_cam_hand), got mode '{cal.mode}'")
    a = load_station(station_path).arm(arm)
    return cal.model_copy(update={"T_world_board": a.T_board_in_base.tolist(), "board": a.board, "board_scale": 1.0})


def pool_calibration(pool: PoolPnpResult, where: str) -> CalibrationResult:
    """A pooled scene-camera result as a calibration with a motionless 'hand' at the arm base."""
    if pool.T_board_in_base is None or pool.board is None:
        raise InputFileError(where, "field 'T_board_in_base'/'board': needed to verify a pool-pnp result")
    zero = PoseSigma(pos_mm=0.0, rot_deg=0.0, pos_xyz_mm=(0.0, 0.0, 0.0), rot_xyz_deg=(0.0, 0.0, 0.0))
    return CalibrationResult(
        exocal_version=__version__,
        mode="eye_to_hand",
        T_cam_world=pool.T_cam_in_base,
        T_hand_board=pool.T_board_in_base,
        K=pool.K,
        dist=pool.dist,
        image_size=pool.image_size,
        captured_at=None,
        n_poses_used=pool.n_frames_used,
        rms_reprojection_px=pool.pooled_rms_px,
        board=boards.load_board(pool.board),
        uncertainty={"T_cam_world": pool.uncertainty, "T_hand_board": zero},
        frames=[],
    )
