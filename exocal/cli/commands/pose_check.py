"""Predicted calibration quality of a pose list (`drive-poses --check`, `render-test --poses`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.table import Table

from exocal.cli.ui import console, warn
from exocal.geometry import kinematics
from exocal.handeye import planning
from exocal.schema import CalibrationResult


def check_pose_list(
    model: kinematics.RobotModel, q_poses: np.ndarray, source: str, calibration: Path | None = None
) -> bool:
    """Print the predicted 1-sigma of a calibration from these poses; True when good enough.

    The setup (camera K and pose, board and its pose on the hand) is the
    simulator's default scene, or a previous ``calibration.json`` of the real station.
    """
    from exocal.schema.json_io import load_model

    if calibration is not None:
        cal = load_model(CalibrationResult, calibration)
        if cal.mode != "eye_to_hand":
            from exocal.errors import ExocalError

            raise ExocalError(f"{calibration}: --calibration for a pose check must be an eye_to_hand result")
        T_cam_in_mount, T_board_in_mount = np.asarray(cal.T_cam_world), np.asarray(cal.T_hand_board)
        K, size, board, setup = np.asarray(cal.K), tuple(cal.image_size), cal.board, str(calibration)
    else:
        from exocal import boards
        from exocal.sim.camera import DEFAULT_CAMERA
        from exocal.sim.scene import DEFAULT_BOARD, DEFAULT_T_BOARD_IN_HAND

        T_cam_in_mount, T_board_in_mount = DEFAULT_CAMERA.T_cam_in_world, DEFAULT_T_BOARD_IN_HAND
        K, size, board = DEFAULT_CAMERA.K, DEFAULT_CAMERA.image_size, boards.load_board(DEFAULT_BOARD)
        setup = "the simulator's default camera and hand board"
    Th = [model.T_hand_in_world(q) for q in q_poses]
    p = planning.plan(Th, T_cam_in_mount, T_board_in_mount, K, size, board)  # type: ignore[arg-type]
    ok, msgs = p.verdict()
    t = Table(title=f"predicted calibration from {source} ({setup})")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    t.add_row("poses showing the whole board", f"{len(p.visible)} / {len(q_poses)}")
    why = p.unconstrained()
    if why is not None:
        t.add_row("camera pose 1-sigma", why)
        t.add_row("board-in-hand 1-sigma", "unconstrained")
    elif p.sigma_camera is not None and p.sigma_board is not None:
        t.add_row("camera pose 1-sigma", f"{p.sigma_camera.pos_mm:.3f} mm / {p.sigma_camera.rot_deg:.4f} deg")
        t.add_row("board-in-hand 1-sigma", f"{p.sigma_board.pos_mm:.3f} mm / {p.sigma_board.rot_deg:.4f} deg")
    if p.motion is not None:
        t.add_row("largest rotation between poses", f"{p.motion.max_rotation_deg:.1f} deg")
    t.add_row("assumed corner noise", f"{planning.DEFAULT_CORNER_NOISE_PX} px")
    t.add_row("verdict", "[green]good enough[/]" if ok else "[red]not good enough[/]")
    console.print(t)
    for i, why in sorted(p.hidden.items()):
        console.print(f"  pose {i}: {why}", highlight=False, markup=False)
    for m in msgs:
        warn(m)
    return ok
