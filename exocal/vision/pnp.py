"""Planar PnP: both IPPE solutions, LM refinement, the one facing the camera, covariance.

Poses are ``T_board_in_cam`` (board frame of docs/frames.md, OpenCV camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import SolveError
from exocal.estimation.uncertainty import propagate_pose, residual_sigma2
from exocal.geometry import conventions, se3
from exocal.geometry.se3 import Array


@dataclass(frozen=True)
class PnPResult:
    T_board_in_cam: Array  # (4, 4)
    rms_px: float
    residuals_px: Array  # (N, 2) [px] observed - projected
    alt_rms_px: float | None  # the other planar solution's RMS (ambiguity indicator)
    cov6: Array | None  # (6, 6) covariance of T_board_in_cam, tangent [rot rad, pos m]; None if not asked for

    @property
    def n_points(self) -> int:
        return len(self.residuals_px)


def project(points_m: ArrayLike, T_obj_in_cam: ArrayLike, K: ArrayLike, dist: ArrayLike) -> Array:
    """(N, 3) object points [m] -> (N, 2) pixels through OpenCV's camera model."""
    rvec, tvec = conventions.T_to_rvec_tvec(T_obj_in_cam)
    pts = np.asarray(points_m, dtype=np.float64).reshape(-1, 1, 3)
    img, _ = cv2.projectPoints(pts, rvec, tvec, np.asarray(K, dtype=np.float64), np.asarray(dist, dtype=np.float64))
    return np.asarray(img, dtype=np.float64).reshape(-1, 2)


def _faces_camera(T_board_in_cam: Array) -> bool:
    # board +z points out of the print; facing the camera means it points back along the viewing ray
    # (towards the camera centre), not merely towards -z_cam: off-axis boards can face it with z_board . z_cam > 0
    return bool(T_board_in_cam[:3, 2] @ T_board_in_cam[:3, 3] < 0)


def solve_pnp(
    object_points_m: ArrayLike,
    image_points_px: ArrayLike,
    K: ArrayLike,
    dist: ArrayLike,
    refine: bool = True,
    covariance: bool = True,
) -> PnPResult:
    """Pose of a planar board (z = 0 points) in the camera; needs >= 4 points."""
    obj = np.ascontiguousarray(np.asarray(object_points_m, dtype=np.float64).reshape(-1, 3))
    img = np.ascontiguousarray(np.asarray(image_points_px, dtype=np.float64).reshape(-1, 2))
    if len(obj) < 4 or len(obj) != len(img):
        raise SolveError(f"PnP needs >= 4 matched points, got {len(obj)} object / {len(img)} image points")
    K = np.asarray(K, dtype=np.float64)
    dist = np.asarray(dist, dtype=np.float64).reshape(-1)
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if n == 0:
        raise SolveError("PnP found no solution (degenerate points?)")
    candidates = []
    for rvec, tvec in zip(rvecs, tvecs, strict=False):
        rvec, tvec = rvec.copy(), tvec.copy()
        if refine:
            rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
        T = conventions.rvec_tvec_to_T(rvec, tvec)
        res = img - project(obj, T, K, dist)
        rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
        candidates.append((not _faces_camera(T), rms, T, res))
    candidates.sort(key=lambda c: (c[0], c[1]))
    _, rms, T, res = candidates[0]
    alt = candidates[1][1] if len(candidates) > 1 else None
    return PnPResult(T, rms, res, alt, pnp_covariance(T, obj, K, dist, res) if covariance else None)


def pnp_jacobian(T_board_in_cam: ArrayLike, object_points_m: ArrayLike, K: ArrayLike, dist: ArrayLike) -> Array:
    """(N, 2, 6) derivative of the projected (N, 3) [m] board points [px] with respect to OpenCV's
    ``[rvec (3) rad, tvec (3) m]`` of ``T_board_in_cam`` (the one PnP Jacobian: ``cv2.projectPoints``)."""
    rvec, tvec = conventions.T_to_rvec_tvec(T_board_in_cam)
    obj = np.asarray(object_points_m, dtype=np.float64).reshape(-1, 1, 3)
    Km, d = np.asarray(K, dtype=np.float64), np.asarray(dist, dtype=np.float64)
    _, jac = cv2.projectPoints(obj, rvec, tvec, Km, d)
    return np.asarray(jac[:, :6], dtype=np.float64).reshape(-1, 2, 6)


def rvec_tvec_cov_to_tangent(T_board_in_cam: ArrayLike, cov_rvec_tvec: ArrayLike) -> Array:
    """(6, 6) covariance of ``[rvec, tvec]`` -> the pose tangent ``[rot rad, pos m]`` of
    :func:`exocal.estimation.uncertainty.pose_tangent` (first order)."""
    rvec, tvec = conventions.T_to_rvec_tvec(T_board_in_cam)
    params = np.concatenate([rvec.ravel(), tvec.ravel()])
    return propagate_pose(lambda p: se3.T_from_rotvec_t(p[:3], p[3:]), params, np.asarray(cov_rvec_tvec))


def pnp_covariance(T_board_in_cam: Array, obj: Array, K: Array, dist: Array, residuals_px: Array) -> Array:
    """(6, 6) tangent covariance of the pose from the Gauss-Newton normal equations, sigma from residuals
    (every corner independent)."""
    J = pnp_jacobian(T_board_in_cam, obj, K, dist).reshape(-1, 6)
    s2 = residual_sigma2(residuals_px, 6)
    try:
        cov_rt = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return np.full((6, 6), np.inf)
    return rvec_tvec_cov_to_tangent(T_board_in_cam, cov_rt)
