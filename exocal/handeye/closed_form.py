"""Closed-form hand-eye initialisation (OpenCV's 7 methods), for both modes.

Notation for one frame i (both modes share one chain, see :mod:`exocal.handeye.chain`):

* eye_to_hand: ``T_board_in_cam_i = inv(T_cam_in_world) @ T_hand_in_world_i @ T_board_in_hand``
* eye_in_hand: ``T_board_in_cam_i = inv(T_cam_in_hand) @ inv(T_hand_in_world_i) @ T_board_in_world``

Both are ``inv(A) @ B_i @ C`` with ``A`` the camera's pose in its fixed frame,
``B_i`` the robot motion and ``C`` the board's pose in its fixed frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from exocal.errors import SolveError
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.vision.opencv_log import opencv_log_below

HAND_EYE_METHODS = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
ROBOT_WORLD_METHODS = {
    "SHAH": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    "LI": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI,
}
ALL_METHODS = (*HAND_EYE_METHODS, *ROBOT_WORLD_METHODS)


@dataclass(frozen=True)
class ChainEstimate:
    """``A`` = camera in its fixed frame, ``C`` = board in its fixed frame (see module doc)."""

    method: str
    T_cam_in_mount: Array  # (4, 4) [m] ``A``
    T_board_in_mount: Array  # (4, 4) [m] ``C``


def chain_motion(T_hand_in_world: Array, mode: str) -> Array:
    """``B_i`` of the module doc: (4, 4) robot motion for the given mode."""
    return T_hand_in_world if mode == "eye_to_hand" else se3.invert(T_hand_in_world)


def _split(Ts: Sequence[Array]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    return [np.ascontiguousarray(T[:3, :3]) for T in Ts], [np.ascontiguousarray(T[:3, 3].reshape(3, 1)) for T in Ts]


def board_from_camera(A: Array, B: Sequence[Array], T_board_in_cam: Sequence[Array]) -> Array:
    """Mean ``C = inv(B_i) @ A @ T_board_in_cam_i`` over frames."""
    Cs = [se3.invert(Bi) @ A @ Ti for Bi, Ti in zip(B, T_board_in_cam, strict=True)]
    return se3.mean_pose(np.stack(Cs))


def closed_form(method: str, B: Sequence[Array], T_board_in_cam: Sequence[Array]) -> ChainEstimate:
    """One of OpenCV's closed-form solvers for ``T_board_in_cam_i = inv(A) B_i C``.

    ``B`` and ``T_board_in_cam``: sequences of (4, 4), at least 3 frames.
    """
    if len(B) < 3:
        raise SolveError(f"closed-form hand-eye needs >= 3 poses, got {len(B)}")
    if method in HAND_EYE_METHODS:
        # calibrateHandEye solves gripper2base_i @ X = X' ... with X = cam2gripper:
        # feed "gripper2base" := inv(B_i)  (so that A plays cam2gripper)
        Rg, tg = _split([se3.invert(Bi) for Bi in B])
        Rt, tt = _split(list(T_board_in_cam))
        # a failed method logs "[ERROR] ... Hand-eye calibration failed!" to stderr: handled here (the solve tries the
        # others, or raises SolveError), so that line would only be noise in the command's output
        with opencv_log_below("silent"):
            R, t = cv2.calibrateHandEye(Rg, tg, Rt, tt, method=HAND_EYE_METHODS[method])
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
            raise SolveError(f"closed-form hand-eye {method} found no solution (degenerate robot motion)")
        A = se3.make_T(R, t.reshape(3))
        return ChainEstimate(method, A, board_from_camera(A, B, T_board_in_cam))
    if method in ROBOT_WORLD_METHODS:
        # world2cam_i = gripper2cam @ base2gripper_i @ inv(base2world), with
        # world2cam := T_board_in_cam_i, base2gripper := B_i  =>  gripper2cam = inv(A), base2world = inv(C)
        Rw, tw = _split(list(T_board_in_cam))
        Rb, tb = _split(list(B))
        R_bw, t_bw, R_gc, t_gc = cv2.calibrateRobotWorldHandEye(Rw, tw, Rb, tb, method=ROBOT_WORLD_METHODS[method])
        A = se3.invert(se3.make_T(R_gc, t_gc.reshape(3)))
        C = se3.invert(se3.make_T(R_bw, t_bw.reshape(3)))
        return ChainEstimate(method, A, C)
    raise SolveError(f"unknown closed-form method '{method}': expected one of {', '.join(ALL_METHODS)}")


def chain_consistency_mm(est: ChainEstimate, B: Sequence[Array], T_board_in_cam: Sequence[Array]) -> float:
    """Median distance [mm] between predicted and PnP board positions: picks the best initial guess."""
    errs = [
        np.linalg.norm((se3.invert(est.T_cam_in_mount) @ Bi @ est.T_board_in_mount)[:3, 3] - Ti[:3, 3]) * 1000.0
        for Bi, Ti in zip(B, T_board_in_cam, strict=True)
    ]
    return float(np.median(errs))


def best_closed_form(B: Sequence[Array], T_board_in_cam: Sequence[Array]) -> ChainEstimate:
    """The closed-form estimate (of all 7) most consistent with the data, no random restarts."""
    if len(B) < 3:
        raise SolveError(f"closed-form hand-eye needs >= 3 poses, got {len(B)}")
    best: tuple[float, ChainEstimate] | None = None
    for m in ALL_METHODS:
        try:
            est = closed_form(m, B, T_board_in_cam)
        except (cv2.error, SolveError, np.linalg.LinAlgError, ValueError):
            continue  # this method found no solution (degenerate motion): try the others
        if not (se3.is_rigid(est.T_cam_in_mount, 1e-3) and se3.is_rigid(est.T_board_in_mount, 1e-3)):
            continue
        score = chain_consistency_mm(est, B, T_board_in_cam)
        if best is None or score < best[0]:
            best = (score, est)
    if best is None:
        raise SolveError("every closed-form hand-eye method failed: the robot motion is degenerate")
    return best[1]
