"""Camera intrinsics from board views (``cv2.calibrateCamera``) and distortion models."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from exocal.errors import SolveError
from exocal.geometry import conventions
from exocal.geometry.se3 import Array

#: ``dist_model`` choices -> indices of [k1, k2, p1, p2, k3] that are free.
DIST_MODELS: dict[str, tuple[int, ...]] = {
    "none": (),
    "k1": (0,),
    "k1k2": (0, 1),
    "k1k2p1p2": (0, 1, 2, 3),
    "full": (0, 1, 2, 3, 4),
}


def dist_model_flags(model: str) -> int:
    """``cv2.calibrateCamera`` flags fixing the coefficients not in ``model``."""
    if model not in DIST_MODELS:
        raise SolveError(f"`dist_model`: unknown distortion model '{model}': expected one of {', '.join(DIST_MODELS)}")
    free = DIST_MODELS[model]
    flags = 0
    if 0 not in free:
        flags |= cv2.CALIB_FIX_K1
    if 1 not in free:
        flags |= cv2.CALIB_FIX_K2
    if 2 not in free:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if 4 not in free:
        flags |= cv2.CALIB_FIX_K3
    return flags


@dataclass(frozen=True)
class IntrinsicsFit:
    K: Array  # (3, 3)
    dist: Array  # (5,)
    rms_px: float
    T_board_in_cam: list[Array]  # per view (4, 4)


def calibrate(
    object_points_m: Sequence[Array],
    image_points_px: Sequence[Array],
    image_size: tuple[int, int],
    dist_model: str = "full",
    K_guess: Array | None = None,
) -> IntrinsicsFit:
    """Zhang calibration over planar views: (n_i, 3) [m] / (n_i, 2) [px] per view."""
    if len(object_points_m) < 3:
        raise SolveError(f"intrinsics calibration needs >= 3 board views, got {len(object_points_m)}")
    flags = dist_model_flags(dist_model)
    K0 = None
    if K_guess is not None:
        K0 = np.array(K_guess, dtype=np.float64)
        flags |= cv2.CALIB_USE_INTRINSIC_GUESS
    obj = [np.ascontiguousarray(o, dtype=np.float32).reshape(-1, 1, 3) for o in object_points_m]
    img = [np.ascontiguousarray(i, dtype=np.float32).reshape(-1, 1, 2) for i in image_points_px]
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    try:
        rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
            obj, img, tuple(int(v) for v in image_size), K0, np.zeros(5), flags=flags, criteria=crit
        )
    except cv2.error as exc:
        raise SolveError(f"cv2.calibrateCamera failed: {exc.err}") from exc
    Ts = [conventions.rvec_tvec_to_T(r, t) for r, t in zip(rvecs, tvecs, strict=True)]
    return IntrinsicsFit(
        np.asarray(K, dtype=np.float64), np.asarray(dist, dtype=np.float64).reshape(-1)[:5], float(rms), Ts
    )
