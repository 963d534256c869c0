"""The MuJoCo overlay picture `exocal solve` and `exocal verify` write: a render at the calibrated camera."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from exocal.cli.ui import warn
from exocal.errors import ExocalError
from exocal.files.capture_folder import Capture
from exocal.handeye import result as calibration
from exocal.report import pictures as report
from exocal.report.verdict import Verdict
from exocal.schema import CalibrationResult

if TYPE_CHECKING:  # mujoco is imported only to draw
    from exocal.sim.scene import RobotScene


def write_overlay(
    cap: Capture,
    cal: CalibrationResult,
    k: int,
    img: np.ndarray,
    path: Path,
    verdict: Verdict,
    scene: RobotScene | None = None,
) -> Verdict | None:
    """MuJoCo render at the calibrated camera over captured frame k (needs joint positions + a known model).

    ``scene``: an open scene of this capture's robot and board (the one a `solve --sim` rendered the
    capture with) to draw with instead of building one: its board is placed at the calibrated pose for
    the picture and put back after. Returns the verdict written on it, or None when the picture was
    skipped (with a warning).
    """
    fr = cap.manifest.frames[k]
    model = cap.manifest.robot.model if cap.manifest.robot else "panda"
    if fr.joint_positions is None or model != "panda":
        warn(f"{path.name} skipped: the frame has no joint_positions or the robot is not the built-in panda")
        return None
    from exocal.sim import render_failures

    try:
        size = tuple(cap.manifest.camera.image_size)
        q = np.asarray(fr.joint_positions)
        T_cam_in_mount, T_board_in_mount = calibration.poses_in_mounts(cal)
        K = np.asarray(cal.K)
        T_cam_in_world = T_cam_in_mount if cal.mode == "eye_to_hand" else cap.T_hand_in_world[k] @ T_cam_in_mount
        if scene is not None and reusable(scene, cap, cal):
            render, mask = _draw_in(scene, q, T_cam_in_world, K, size, T_board_in_mount)
        else:
            with _new_scene(cap, cal, T_cam_in_mount, T_board_in_mount) as own:
                render, mask = _draw_in(own, q, T_cam_in_world, K, size, T_board_in_mount)
        title = f"{cap.image_paths[k].name}: render at the calibrated camera (yellow: robot outline)"
        pic = report.overlay_image(img, render, mask, title)
        pic = report.side_by_side(pic, img, ("render over the frame", "captured frame alone"))
        return report.write_png(path, pic, verdict)
    except ExocalError as exc:
        warn(f"{path.name} skipped: {exc}")
    except render_failures() as exc:  # the picture is optional: no EGL, no display, ...
        warn(f"{path.name} skipped: rendering failed ({type(exc).__name__}: {exc})")
    return None


def reusable(scene: RobotScene, cap: Capture, cal: CalibrationResult) -> bool:
    """Whether ``scene`` draws what a scene built for this calibration would: the built-in Panda in the
    calibration's mode, the capture's board at print scale 1, a buffer as large as the capture's frames."""
    w, h = (int(v) for v in cap.manifest.camera.image_size)
    return (
        scene.name == "panda"
        and scene.mode == cal.mode
        and scene.board == cap.board
        and scene.board_scale == 1.0
        and w <= scene.model.vis.global_.offwidth
        and h <= scene.model.vis.global_.offheight
    )


def _new_scene(
    cap: Capture, cal: CalibrationResult, T_cam_in_mount: np.ndarray, T_board_in_mount: np.ndarray
) -> RobotScene:
    from exocal.sim.scene import RobotScene

    if cal.mode == "eye_to_hand":
        return RobotScene(board=cap.board, T_board_in_hand=T_board_in_mount)
    return RobotScene(
        board=cap.board, mode="eye_in_hand", T_board_in_world=T_board_in_mount, T_cam_in_hand=T_cam_in_mount
    )


def _draw_in(
    scene: RobotScene,
    q: np.ndarray,
    T_cam_in_world: np.ndarray,
    K: np.ndarray,
    size: tuple[int, ...],
    T_board_in_mount: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(render, robot mask) from ``scene`` with its board at ``T_board_in_mount`` (put back after)."""
    before = scene.T_board_in_hand if scene.mode == "eye_to_hand" else scene.T_board_in_world
    scene.place_board(T_board_in_mount)
    try:
        return scene.render_view(q, T_cam_in_world, K, size), scene.segmentation(q, T_cam_in_world, K, size)
    finally:
        scene.place_board(before)
