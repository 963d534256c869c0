"""Default thresholds of ``exocal verify`` from the calibration itself.

A held-out frame of a good calibration predicts about as well as the frames it was
fitted on, plus the uncertainty of the calibrated camera pose. The gate is

    ``max_rms_px = GATE_FACTOR x worst in-sample frame RMS + GATE_SIGMAS x propagated 1-sigma [px]``
    ``max_err_mm = GATE_FACTOR x worst in-sample frame 3D error + GATE_SIGMAS x propagated 1-sigma [mm]``

where a frame's 3D error is the distance between the board pose predicted through the
chain and the frame's own PnP, and the propagated 1-sigma is the predicted-pixel sigma
of the solve's covariance (RMS over the corners), seen in millimetres at the median board
distance (``sigma_px x distance / fx``). A held-out frame farther than that median
distance gets the mm limit scaled by its distance over the median (extrapolated 3D errors
grow with the distance). Each limit is at least GATE_MIN_PX / GATE_MIN_MM, and the basis text
says so where that floor applies.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from exocal.geometry import se3
from exocal.geometry.projection import K_dist_from_vector
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainModel, RefineResult
from exocal.handeye.model_candidates import Candidate
from exocal.handeye.observations import chain_data
from exocal.schema import VerifyThresholds
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

GATE_FACTOR = 2.0
GATE_SIGMAS = 3.0
#: Floors: sub-pixel / sub-millimetre gates would fail on rounding alone.
GATE_MIN_PX = 0.5
GATE_MIN_MM = 0.5
#: How the basis text ends: the mm limit's growth with the distance (left out where a given mm limit replaces it).
GROWS_CLAUSE = "; the mm limit grows with the distance beyond"


def default_thresholds(
    frame_rms_px: Sequence[float],
    frame_err_mm: Sequence[float],
    sigma_px: float,
    distance_m: float,
    fx_px: float,
) -> VerifyThresholds:
    """The gate from the in-sample frames (RMS [px], 3D error [mm]) and the propagated 1-sigma [px]."""
    worst_px = float(np.max(frame_rms_px))
    worst_mm = float(np.max(frame_err_mm))
    sig_px = float(sigma_px)
    sig_mm = sig_px * distance_m * 1000.0 / fx_px
    raw_px = GATE_FACTOR * worst_px + GATE_SIGMAS * sig_px
    raw_mm = GATE_FACTOR * worst_mm + GATE_SIGMAS * sig_mm
    max_px, max_mm = max(raw_px, GATE_MIN_PX), max(raw_mm, GATE_MIN_MM)
    floors = [f"{v:g} {unit}" for raw, v, unit in ((raw_px, GATE_MIN_PX, "px"), (raw_mm, GATE_MIN_MM, "mm")) if raw < v]
    basis = (
        f"from the calibration: {GATE_FACTOR:g} x the worst in-sample frame ({worst_px:.2f} px / {worst_mm:.2f} mm) "
        f"+ {GATE_SIGMAS:g} x the propagated prediction 1-sigma ({sig_px:.2f} px / {sig_mm:.2f} mm)"
        + (f", at least {' / '.join(floors)}" if floors else "")
        + f"{GROWS_CLAUSE} {distance_m:.2f} m"
    )
    return VerifyThresholds(max_rms_px=max_px, max_err_mm=max_mm, reference_distance_m=distance_m, basis=basis)


def gate_of_solve(
    final: RefineResult,
    model: Candidate,
    obs: Sequence[BoardObservation],
    B: Sequence[Array],
    frame_rms_px: Sequence[float],
) -> VerifyThresholds:
    """The gate of a solve from its used frames (``obs``, robot motions ``B``, chain RMS per frame).

    The propagated 1-sigma is the RMS over the used corners of the predicted-pixel sigma, ``diag(J cov J^T)``
    with the solve's parameter covariance (so camera, board and intrinsics correlations are kept)."""
    u = final.unknowns
    K, dist = K_dist_from_vector(u.intrinsics)
    errs, dists = [], []
    for o, b in zip(obs, B, strict=True):
        T_board_in_cam_pred = se3.invert(u.T_cam_in_mount) @ b @ u.T_board_in_mount
        T_board_in_cam_pnp = pnp.solve_pnp(u.board_scale * o.object_points_m, o.image_points_px, K, dist).T_board_in_cam
        errs.append(se3.pose_error(T_board_in_cam_pred, T_board_in_cam_pnp)[0])
        dists.append(float(np.linalg.norm(T_board_in_cam_pnp[:3, 3])))
    m = ChainModel(chain_data(obs, B), u, model.free_intrinsics, model.free_scale)
    J = m.jacobian(m.x0())
    cov = final.cov_params
    sigma_px = 0.0
    if cov.shape == (J.shape[1], J.shape[1]):
        var = np.einsum("ij,jk,ik->i", J, cov, J)
        sigma_px = float(np.sqrt(max(2.0 * float(np.mean(var)), 0.0)))
    return default_thresholds(frame_rms_px, errs, sigma_px, float(np.median(dists)), float(K[0, 0]))
