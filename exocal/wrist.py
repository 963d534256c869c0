"""Wrist verify: an eye-in-hand calibration checked against the arm's base board (SPEC section 6)."""

from __future__ import annotations

from pathlib import Path

from exocal.errors import ExocalError
from exocal.schema import CalibrationResult
from exocal.station import load_station


def base_board_calibration(cal: CalibrationResult, station_path: Path, arm: str) -> CalibrationResult:
    """The eye-in-hand chain with its board replaced by the arm's base board at its station pose.

    Predicts ``T_board_in_cam = inv(T_cam_in_hand) @ inv(T_hand_in_base) @ T_board_in_base``.
    """
    if cal.mode != "eye_in_hand":
        raise ExocalError(f"wrist verify needs an eye_in_hand calibration (T_cam_hand), got mode '{cal.mode}'")
    a = load_station(station_path).arm(arm)
    return cal.model_copy(update={"T_world_board": a.T_board_in_base.tolist(), "board": a.board, "board_scale": 1.0})
