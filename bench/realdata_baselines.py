"""Baselines for the real-data benchmark, on the same detections as exocal's solve.

* ``rigid_fitter``: a plain rigid-chain reprojection fit with the given K (and dist) held fixed:
  least squares over the 12 pose parameters of ``T_A`` and ``T_C`` only (scipy), started from
  OpenCV's best closed form. No FK-error model, no intrinsics, no board scale, no outlier rejection.
* ``closed_form_fitter(method)``: one of OpenCV's closed forms (calibrateHandEye TSAI / PARK /
  HORAUD / ANDREFF / DANIILIDIS, calibrateRobotWorldHandEye SHAH / LI) on per-frame PnP poses
  (IPPE + LM) under the given K.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from bench.realdata import Detections, Fit, Fitter, mount_poses
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.vision import pnp


def _given(det: Detections) -> tuple[Array, Array]:
    if det.K_given is None:
        raise ValueError("the baselines need the capture's K (camera.K in capture.json)")
    return det.K_given, np.zeros(5) if det.dist_given is None else det.dist_given


def _pnp_poses(det: Detections, frames: list[int], K: Array, dist: Array) -> list[Array]:
    out = []
    for i in frames:
        o = det.obs[i]
        assert o is not None
        out.append(pnp.solve_pnp(o.object_points_m, o.image_points_px, K, dist, covariance=False).T_board_in_cam)
    return out


def closed_form_fitter(method: str) -> Fitter:
    def fit(det: Detections, train: list[int]) -> Fit:
        K, dist = _given(det)
        est = handeye.closed_form(method, [det.B(i) for i in train], _pnp_poses(det, train, K, dist))
        return Fit(*mount_poses(est), K, dist)

    return fit


def _pose(x: Array) -> Array:
    return se3.T_from_rotvec_t(x[:3], x[3:6])


def rigid_fitter(det: Detections, train: list[int]) -> Fit:
    K, dist = _given(det)
    init = handeye.best_closed_form([det.B(i) for i in train], _pnp_poses(det, train, K, dist))
    obs = [det.obs[i] for i in train]
    B = [det.B(i) for i in train]

    def residuals(x: Array) -> Array:
        A_inv, C = se3.invert(_pose(x[:6])), _pose(x[6:])
        r = []
        for o, Bi in zip(obs, B, strict=True):
            assert o is not None
            r.append((pnp.project(o.object_points_m, A_inv @ Bi @ C, K, dist) - o.image_points_px).ravel())
        return np.concatenate(r)

    x0 = np.concatenate([np.concatenate(se3.T_to_rotvec_t(T)) for T in mount_poses(init)])
    sol = least_squares(residuals, x0, method="lm", x_scale="jac")
    return Fit(_pose(sol.x[:6]), _pose(sol.x[6:]), K, dist)
