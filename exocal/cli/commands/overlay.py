"""The MuJoCo overlay picture `exocal solve` and `exocal verify` write: a render at the calibrated camera."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from exocal.cli.ui import warn
from exocal.errors import ExocalError
from exocal.files.capture_folder import Capture
from exocal.handeye import result as calibration
from exocal.report import pictures as report
from exocal.report.verdict import Verdict
from exocal.schema import CalibrationResult


def write_overlay(
    cap: Capture, cal: CalibrationResult, k: int, img: np.ndarray, path: Path, verdict: Verdict
) -> Verdict | None:
    """MuJoCo render at the calibrated camera over captured frame k (needs joint positions + a known model).

    Returns the verdict written on it, or None when the picture was skipped (with a warning).
    """
    fr = cap.manifest.frames[k]
    model = cap.manifest.robot.model if cap.manifest.robot else "panda"
    if fr.joint_positions is None or model != "panda":
        warn(f"{path.name} skipped: the frame has no joint_positions or the robot is not the built-in panda")
        return None
    try:
        from exocal.sim.scene import RobotScene

        size = tuple(cap.manifest.camera.image_size)
        q = np.asarray(fr.joint_positions)
        T_cam_in_mount, T_board_in_mount = calibration.poses_in_mounts(cal)
        K = np.asarray(cal.K)
        e2h = cal.mode == "eye_to_hand"
        kw = (
            {"T_board_in_hand": T_board_in_mount}
            if e2h
            else {"mode": "eye_in_hand", "T_board_in_world": T_board_in_mount, "T_cam_in_hand": T_cam_in_mount}
        )
        scene = RobotScene(board=cap.board, **kw)  # type: ignore[arg-type]
        try:
            T_cam = T_cam_in_mount if e2h else cap.T_hand_in_world[k] @ T_cam_in_mount
            render = scene.render_view(q, T_cam, K, size)
            mask = scene.segmentation(q, T_cam, K, size)
        finally:
            scene.close()
        title = f"{cap.image_paths[k].name}: render at the calibrated camera (yellow: robot outline)"
        pic = report.overlay_image(img, render, mask, title)
        pic = report.side_by_side(pic, img, ("render over the frame", "captured frame alone"))
        return report.write_png(path, pic, verdict)
    except ExocalError as exc:
        warn(f"{path.name} skipped: {exc}")
    except Exception as exc:  # the picture is optional: no EGL, no display, ...
        warn(f"{path.name} skipped: rendering failed ({type(exc).__name__}: {exc})")
    return None
