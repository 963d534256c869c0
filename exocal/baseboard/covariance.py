"""Honest covariance of a pooled board pose.

Honest uncertainty: corners of the same static scene share most of their error across
frames (same board, same camera, same rendering/print defects; only sensor noise is new
each frame). A covariance that treats the ``n_frames x n_corners`` points as independent is
over-confident by up to ``sqrt(n_frames)``. :func:`exocal.baseboard.pooled.pooled_solve` therefore uses a
cluster-robust (sandwich) covariance with one cluster per physical corner (marker id and
corner index): errors of one corner may be correlated arbitrarily across frames, corners
are independent of each other. With independent per-frame noise it reduces to the usual
estimate; with fully repeated errors it is ``n_frames`` times larger in variance.

Errors shared by all frames that look like a small change of the board pose (rendering,
print, detector) leave little trace in the residuals. A floor covers them: a static corner
error of :data:`exocal.baseboard.pooled.STATIC_CORNER_PX` per corner, independent between corners and
identical in every frame, i.e. the covariance of ONE frame's corners at that sigma, added to the
above. The values are calibrated, not derived (bench/bench_pool.py, YAM sim, err/sigma ~1):

* edge corners of a blurred image (``corner_union``, ``mean_image``): 0.05 px. A 0.5 px lens blur
  lets neighbouring edges into the corner fits of ~31 px markers 3 px apart: ~0.04 px of bias
  per corner, ~0.9 mm of camera position, in every frame alike;
* the photometric pose (``photometric``; its noise part is the fit's own ``s^2 (J^T J)^-1``):
  0.005 px, the model's remaining mismatch with the renderer (~0.1 mm);
* the mean image's corners when the photometric fit found the image sharp (``sharp``): 0, the
  corner covariance alone already covers the error there (err/sigma 0.4-1.2).

Real rigs add print and mount tolerances that no image can show.
"""

from __future__ import annotations

import numpy as np

from exocal.baseboard.station import T_cam_in_base
from exocal.estimation.uncertainty import propagate_pose
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.vision.pnp import pnp_jacobian


def corner_cluster_covariance(
    T_board_in_cam: Array, obj: Array, K: Array, dist: Array, residuals_px: Array, clusters: np.ndarray
) -> Array:
    """(6, 6) covariance of OpenCV's ``[rvec, tvec]`` of a pooled PnP, cluster-robust with one cluster per
    physical corner (``clusters`` (N,) labels of the (N, 3) [m] points ``obj``): the sandwich with a
    ``G / (G - 6)`` small-sample correction. Not the per-frame CR2 of the hand-eye chain
    (:func:`exocal.estimation.uncertainty.cr2_cluster_covariance`)."""
    J = pnp_jacobian(T_board_in_cam, obj, K, dist)  # (N, 2, 6)
    r = np.asarray(residuals_px, dtype=np.float64).reshape(-1, 2)
    bread = np.linalg.inv(np.einsum("nij,nik->jk", J, J))
    score = np.einsum("nij,ni->nj", J, r)  # (N, 6): J_i^T r_i
    uniq, inv = np.unique(clusters, return_inverse=True)
    per_cluster = np.zeros((len(uniq), 6))
    np.add.at(per_cluster, inv, score)
    meat = per_cluster.T @ per_cluster
    g = len(uniq)
    correction = g / max(g - 6, 1)
    return np.asarray(correction * bread @ meat @ bread, dtype=np.float64)


def static_covariance(T_board_in_cam: Array, obj: Array, K: Array, dist: Array, sigma_px: float) -> Array:
    """(6, 6) covariance of ``[rvec, tvec]`` from a ``sigma_px`` error on each of the (N, 3) [m] corners once."""
    J = pnp_jacobian(T_board_in_cam, obj, K, dist).reshape(-1, 6)
    return np.asarray(sigma_px**2 * np.linalg.inv(J.T @ J), dtype=np.float64)


def cam_in_base_cov(T_board_in_base: Array, T_board_in_cam: Array, cov6_board_in_cam: Array) -> Array:
    """(6, 6) covariance of ``T_cam_in_base`` (its own tangent) from that of ``T_board_in_cam``."""
    T0 = np.asarray(T_board_in_cam, dtype=np.float64)

    def f(xi: Array) -> Array:
        T = se3.make_T(T0[:3, :3] @ se3.rotvec_to_R(xi[:3]), T0[:3, 3] + xi[3:])
        return T_cam_in_base(T_board_in_base, T)

    return propagate_pose(f, np.zeros(6), cov6_board_in_cam)
