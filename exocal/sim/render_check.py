"""Detect the board in a render and compare its PnP pose with the scene's ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import SolveError
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.sim.scene import RobotScene
from exocal.vision import detect, pnp
from exocal.vision.axes import draw_frame_axes


@dataclass(frozen=True)
class RenderCheck:
    n_markers: int
    marker_px: float | None  # median marker edge [px]
    ids: np.ndarray  # (M,) int marker ids of the board
    corners_px: Array  # (M, 4, 2) [px] their corners
    T_board_in_cam: Array | None  # (4, 4) from PnP (None when too few markers)
    T_board_in_cam_true: Array  # (4, 4) ground truth
    rms_px: float | None
    pose_err: tuple[float, float] | None  # (position [mm], rotation [deg]) PnP vs ground truth
    miss_reason: str | None
    chessboard_ids: np.ndarray | None = None  # ChArUco: (C,) chessboard corner ids found
    chessboard_px: Array | None = None  # ChArUco: (C, 2) [px] their positions


def check_render(scene: RobotScene, q_rad: ArrayLike, image: np.ndarray) -> RenderCheck:
    """Detect ``scene.board`` in ``image`` (rendered at ``q_rad``) and solve PnP with the true K."""
    obs, det = detect.detect_board(image, scene.board)
    T_true = se3.invert(scene.T_cam_in_world_at(q_rad)) @ scene.T_board_in_world_at(q_rad)
    mine = np.isin(det.ids, np.asarray(scene.board.ids))
    T_est = rms = err = None
    if obs.n_corners >= 4:
        try:
            res = pnp.solve_pnp(
                obs.object_points_m * scene.board_scale, obs.image_points_px, scene.camera.K, np.zeros(5)
            )
            T_est, rms = res.T_board_in_cam, res.rms_px
            err = se3.pose_error(T_est, T_true)
        except SolveError:
            pass
    return RenderCheck(
        n_markers=obs.n_markers,
        marker_px=obs.marker_px,
        ids=det.ids[mine],
        corners_px=det.corners_px[mine],
        T_board_in_cam=T_est,
        T_board_in_cam_true=T_true,
        rms_px=rms,
        pose_err=err,
        miss_reason=None if obs.n_markers else detect.describe_miss(det, scene.board),
        chessboard_ids=obs.ids if obs.points_per_id == 1 else None,
        chessboard_px=obs.image_points_px if obs.points_per_id == 1 else None,
    )


def annotate(image_bgr: np.ndarray, check: RenderCheck, K: ArrayLike, axis_m: float = 0.05) -> np.ndarray:
    """Copy of the image with the detected markers and the PnP board axes (x red, y green, z blue)."""
    out = np.ascontiguousarray(image_bgr.copy())
    if check.n_markers:
        corners = [c.reshape(1, 4, 2).astype(np.float32) for c in check.corners_px]
        cv2.aruco.drawDetectedMarkers(out, corners, check.ids.reshape(-1, 1).astype(np.int32))
    if check.chessboard_px is not None and check.chessboard_ids is not None and len(check.chessboard_ids):
        cv2.aruco.drawDetectedCornersCharuco(
            out,
            check.chessboard_px.reshape(-1, 1, 2).astype(np.float32),
            check.chessboard_ids.reshape(-1, 1).astype(np.int32),
            (255, 0, 255),
        )
    if check.T_board_in_cam is not None:
        draw_frame_axes(out, K, None, check.T_board_in_cam, axis_m, 3)
    return out
