"""Photometric board pose: fit a rendered model of the whole board to the image pixels.

Corner detectors see a marker edge through a window a few pixels wide. On small, tightly
spaced markers (the 3x3 base boards at ~1.2 m: ~31 px markers, 3 px gaps) a lens blur of
half a pixel already lets the neighbouring edges into that window, and every corner moves
by a few hundredths of a pixel, the same way in every frame: ~1 mm of camera position
(bench/bench_pool.py, "0.5 px lens blur"). No amount of pooling removes it.

Here the board's known print is rendered into the image instead (:mod:`exocal.board_render`:
each pixel integrates the print over its area), a Gaussian blur of fitted width stands in for
the lens, and a gain and offset
that vary linearly over the board stand in for the lighting. The board pose (6 DoF) and the
blur are fitted by Gauss-Newton/Levenberg-Marquardt on the pixel residuals, with the
Jacobian from the model image's gradient and the image motion of each board point; the
gain and offset are solved linearly at every step (variable projection).
Neighbouring edges are part of the model, so they bias nothing. Lens distortion is handled
exactly: the sample grid is undistorted once.

The fit refines a pose that is already good (within ~1 px): the mean-image corner PnP of
:mod:`exocal.mean_image`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal import boards, se3
from exocal.board_render import BoardRenderer, blur
from exocal.schema import BoardSpec
from exocal.se3 import Array

#: Extra white around the marker area that the model may show [fraction of the separation].
MARGIN_SEPARATIONS = 1.0
MAX_ITERATIONS = 10
#: Blur width [px] is kept within this range.
MAX_BLUR_PX = 3.0
BLUR_VAR_STEP_PX2 = 0.01
#: Converged when a step is below these (1e-6 rad is 1.2 um of camera position at 1.2 m).
STEP_ROT_RAD = 1e-6
STEP_POS_M = 1e-6


@dataclass(frozen=True)
class PhotometricFit:
    T_board_in_cam: Array  # (4, 4) [m]
    blur_px: float  # fitted Gaussian blur sigma [px]
    rms_dn: float  # RMS pixel residual [DN]
    n_pixels: int
    iterations: int
    converged: bool
    cov6: Array  # (6, 6) s^2 (J^T J)^-1 of [rot (rad, local), pos (m)] (see uncertainty.pose_tangent)


def fit_board_pose(
    gray: np.ndarray,
    origin_px: tuple[int, int],
    T0_board_in_cam: ArrayLike,
    K: ArrayLike,
    dist: ArrayLike,
    spec: BoardSpec,
    blur0_px: float = 0.5,
    max_iterations: int = MAX_ITERATIONS,
) -> PhotometricFit:
    """Refine ``T0_board_in_cam`` on the (h, w) ``gray`` patch whose pixel [0, 0] is ``origin_px`` of the image."""
    img = np.asarray(gray, dtype=np.float64)
    Km = np.asarray(K, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    T = np.array(T0_board_in_cam, dtype=np.float64)
    problem = _Problem(img, origin_px, T, Km, d, spec)
    sigma = float(np.clip(blur0_px, 0.0, MAX_BLUR_PX))
    ev = problem.evaluate(T, sigma)
    lam, converged, iterations = 1e-4, False, 0
    while iterations < max_iterations and not converged:
        iterations += 1
        J = problem.jacobian(T, sigma, ev, exact=True)  # d model / d [rot, pos, blur variance]
        JTJ, g = J.T @ J, J.T @ ev.residual
        scale = np.sqrt(np.maximum(np.diag(JTJ), 1e-30))
        accepted = False
        step = np.zeros(7)
        for _ in range(8):
            step = np.linalg.solve(JTJ / np.outer(scale, scale) + lam * np.eye(7), g / scale) / scale
            T_new = se3.make_T(T[:3, :3] @ se3.rotvec_to_R(step[:3]), T[:3, 3] + step[3:6])
            s_new = float(np.sqrt(np.clip(sigma**2 + step[6], 0.0, MAX_BLUR_PX**2)))
            ev_new = problem.evaluate(T_new, s_new)
            if ev_new.cost <= ev.cost:
                T, sigma, ev, accepted = T_new, s_new, ev_new, True
                lam = max(lam / 10.0, 1e-9)
                break
            lam *= 10.0
        small = bool(np.linalg.norm(step[:3]) < STEP_ROT_RAD and np.linalg.norm(step[3:6]) < STEP_POS_M)
        converged = small or not accepted  # no step lowers the cost any more: a minimum
    n = len(ev.residual)
    J_pose = problem.jacobian(T, sigma, ev)[:, :6]
    s2 = ev.cost / max(n - 13, 1)  # 6 pose + 1 blur + 6 photometric parameters
    try:
        cov6: Array = s2 * np.linalg.inv(J_pose.T @ J_pose).astype(np.float64)
    except np.linalg.LinAlgError:
        cov6 = np.full((6, 6), np.inf)
    return PhotometricFit(T, sigma, float(np.sqrt(ev.cost / n)), n, iterations, converged, cov6)


@dataclass(frozen=True)
class _Evaluation:
    residual: Array  # (N,) [DN] image - model over the mask
    coef: Array  # (6,) offset and gain, each linear over the board
    sharp: np.ndarray  # (h, w) unblurred model
    model: np.ndarray  # (h, w) blurred model (0..1)
    design: Array  # (N, 6) the linear offset/gain columns at this model

    @property
    def cost(self) -> float:
        return float(self.residual @ self.residual)


class _Problem:
    """The pixels fitted (the board and a separation's width of white around it) and their model."""

    def __init__(self, img: Array, origin_px: tuple[int, int], T0: Array, K: Array, d: Array, spec: BoardSpec):
        self.model = BoardRenderer(spec, origin_px, (img.shape[0], img.shape[1]), K, d)
        w_m, h_m = boards.extent_m(spec)
        margin = MARGIN_SEPARATIONS * spec.marker_separation_m
        bx, by = self.model.board_xy(T0, self.model.cx, self.model.cy)
        mask = (np.abs(bx) < w_m / 2 + margin) & (np.abs(by) < h_m / 2 + margin)
        b = 4  # keep off the patch border (blur kernel, central differences)
        mask[:b], mask[-b:], mask[:, :b], mask[:, -b:] = False, False, False, False
        self.mask = mask
        self.pixels = img[mask]
        self.yy, self.xx = np.nonzero(mask)
        self.cxm, self.cym = self.model.cx[mask], self.model.cy[mask]
        self.xn = (self.xx - self.xx.mean()) / max(img.shape[1], 1)
        self.yn = (self.yy - self.yy.mean()) / max(img.shape[0], 1)

    def _design(self, m: Array) -> Array:
        return np.column_stack([np.ones_like(m), self.xn, self.yn, m, m * self.xn, m * self.yn])

    def evaluate(self, T: Array, sigma: float) -> _Evaluation:
        sharp = self.model.sharp(T)
        m = blur(sharp, sigma)
        D = self._design(m[self.mask])
        coef = np.asarray(np.linalg.lstsq(D, self.pixels, rcond=None)[0], dtype=np.float64)
        return _Evaluation(self.pixels - D @ coef, coef, sharp, m, D)

    def jacobian(self, T: Array, sigma: float, ev: _Evaluation, exact: bool = True) -> Array:
        """(N, 7) d model / d [rot local (rad), pos (m), blur (px)]: the model moves with the board
        (d model = -grad(model) . d pixel), the blur's variance [px^2] by finite differences; both
        projected off the span of the linear offset/gain columns.

        ``exact``: the gradient of the blurred, area-sampled print (4 more renders); else the central
        difference of the model's pixels (a pixel apart: ~35 % too small on these sharp edges, which
        only slows Gauss-Newton down a little; used while iterating).
        """
        gain = ev.coef[3] + ev.coef[4] * self.xn + ev.coef[5] * self.yn
        if exact:
            sgx, sgy = self.model.sharp_gradient(T)
            gx, gy = blur(sgx, sigma)[self.mask], blur(sgy, sigma)[self.mask]  # blur and derivative commute
        else:
            m, yy, xx = ev.model, self.yy, self.xx
            gx = 0.5 * (m[yy, xx + 1] - m[yy, xx - 1])
            gy = 0.5 * (m[yy + 1, xx] - m[yy - 1, xx])
        du, dv = self.model.motion(T, self.cxm, self.cym)
        J_pose = -(gx[:, None] * du + gy[:, None] * dv) * gain[:, None]
        # the blur enters as its variance: the model moves linearly with it even at no blur
        v = sigma**2
        v_hi, v_lo = min(v + BLUR_VAR_STEP_PX2, MAX_BLUR_PX**2), max(v - BLUR_VAR_STEP_PX2, 0.0)
        hi, lo = blur(ev.sharp, np.sqrt(v_hi))[self.mask], blur(ev.sharp, np.sqrt(v_lo))[self.mask]
        J = np.column_stack([J_pose, (hi - lo) / max(v_hi - v_lo, 1e-12) * gain])
        # the offset/gain are re-solved at every evaluation (variable projection): what they can absorb
        # (a blur also lowers the contrast) is no change of the residual
        return J - ev.design @ np.linalg.lstsq(ev.design, J, rcond=None)[0]
