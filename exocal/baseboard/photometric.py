"""Photometric board pose: fit a rendered model of the whole board to the image pixels.

Corner detectors see a marker edge through a window a few pixels wide. On small, tightly
spaced markers (the 3x3 base boards at ~1.2 m: ~31 px markers, 3 px gaps) a lens blur of
half a pixel already lets the neighbouring edges into that window, and every corner moves
by a few hundredths of a pixel, the same way in every frame: ~1 mm of camera position
(bench/bench_pool.py, "0.5 px lens blur"). No amount of pooling removes it.

Here the board's known print is rendered into the image instead (:mod:`exocal.boards.render`:
each pixel integrates the print over its area), a Gaussian blur of fitted width stands in for
the lens, and a gain and offset
that vary linearly over the board stand in for the lighting. The board pose (6 DoF) and the
blur are fitted by Gauss-Newton/Levenberg-Marquardt on the pixel residuals, with the
Jacobian from the model image's gradient and the image motion of each board point; the
gain and offset are solved linearly at every step (variable projection).
Neighbouring edges are part of the model, so they bias nothing. Lens distortion is handled
exactly: the sample grid is undistorted once.

The fit refines a pose that is already good (within ~1 px): the mean-image corner PnP of
:mod:`exocal.baseboard.mean_image`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike

from exocal import boards
from exocal.boards.render import BoardRenderer
from exocal.estimation.lm import Damping, damped_search, marquardt_step
from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec

#: Extra white around the marker area that the model may show [fraction of the separation].
MARGIN_SEPARATIONS = 1.0
MAX_ITERATIONS = 10
#: Lens blur variance [px^2] is kept within [0, MAX_BLUR_PX^2]; finite-difference step for its column.
MAX_BLUR_PX = 3.0
BLUR_VAR_STEP_PX2 = 0.01
#: Pixel-level spread (demosaicing, crosstalk): a 3-tap kernel [a, 1 - 2a, a] per axis, a in [0, MAX_SPREAD].
MAX_SPREAD = 0.25
SPREAD_STEP = 0.005
#: Converged when a step is below these (1e-6 rad is 1.2 um of camera position at 1.2 m).
STEP_ROT_RAD = 1e-6
STEP_POS_M = 1e-6


@dataclass(frozen=True)
class PhotometricFit:
    T_board_in_cam: Array  # (4, 4) [m]
    lens_blur_px: float  # fitted Gaussian lens blur sigma [px] (before pixel integration)
    pixel_spread: float  # fitted 3-tap pixel-level spread a (variance 2a [px^2] per axis)
    rms_dn: float  # RMS pixel residual [DN]
    n_pixels: int
    iterations: int
    converged: bool
    cov6: Array  # (6, 6) s^2 (J^T J)^-1 of [rot (rad, local), pos (m)] (see uncertainty.pose_tangent)
    initial_cost_per_obs: float  # 0.5 * squared residual [DN^2] per pixel at the start
    final_cost_per_obs: float  # the same at the fit

    @property
    def blur_px(self) -> float:
        """Total blur sigma [px] beyond the pixel's own area: sqrt(lens variance + pixel-level variance)."""
        return float(np.sqrt(self.lens_blur_px**2 + 2.0 * self.pixel_spread))


def fit_board_pose(
    gray: np.ndarray,
    origin_px: tuple[int, int],
    T0_board_in_cam: ArrayLike,
    K: ArrayLike,
    dist: ArrayLike,
    spec: BoardSpec,
    blur0_px: float = 0.5,
    max_iterations: int | None = None,
) -> PhotometricFit:
    """Refine ``T0_board_in_cam`` on the (h, w) ``gray`` patch whose pixel [0, 0] is ``origin_px`` of the image.

    Parameters fitted: the pose, the lens blur's variance and the pixel-level spread (the two blurs
    differ in shape: a lens blurs before the pixels integrate, demosaicing after). ``converged`` is
    False when the iterations ran out, or when not one step lowered the cost (the start is then
    returned as it was: nothing was fitted).
    """
    img = np.asarray(gray, dtype=np.float64)
    Km = np.asarray(K, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    T = np.array(T0_board_in_cam, dtype=np.float64)
    problem = PhotometricModel(img, origin_px, T, Km, d, spec)
    blur = np.array([min(blur0_px, MAX_BLUR_PX) ** 2, 0.0])  # [lens variance px^2, pixel spread a]
    ev = problem.evaluate(T, blur)
    limit = MAX_ITERATIONS if max_iterations is None else max_iterations
    initial_cost = ev.cost
    damping = Damping(lam=1e-4, lam_min=1e-9, max_tries=8)
    converged, iterations, n_accepted = False, 0, 0
    while iterations < limit and not converged:
        iterations += 1
        J = problem.jacobian(T, blur, ev)  # d model / d [rot, pos, lens variance, pixel spread]
        JTJ, g = J.T @ J, J.T @ ev.residual
        tried = [np.zeros(8)]  # the last step tried (accepted or not)

        def attempt(
            lam: float, T: Array = T, blur: Array = blur, JTJ: Array = JTJ, g: Array = g, tried: list = tried
        ) -> tuple[tuple[Array, Array, _Evaluation], float]:
            step = tried[0] = _bounded_step(JTJ, g, lam, blur)
            T_new = se3.make_T(T[:3, :3] @ se3.rotvec_to_R(step[:3]), T[:3, 3] + step[3:6])
            b_new = np.clip(blur + step[6:], 0.0, [MAX_BLUR_PX**2, MAX_SPREAD])
            ev_new = problem.evaluate(T_new, b_new)
            return (T_new, b_new, ev_new), ev_new.cost

        found = damped_search(damping, ev.cost, attempt)
        accepted = found.candidate is not None
        if found.candidate is not None:
            T, blur, ev = found.candidate
            n_accepted += 1
        step = tried[0]
        small = bool(np.linalg.norm(step[:3]) < STEP_ROT_RAD and np.linalg.norm(step[3:6]) < STEP_POS_M)
        # a minimum: the step is negligible, or no step lowers the cost any more (after at least one did)
        converged = small or (not accepted and n_accepted > 0)
        if not accepted and not converged:
            break
    n = len(ev.residual)
    J = problem.jacobian(T, blur, ev)
    s2 = ev.cost / max(n - 14, 1)  # 6 pose + 2 blur + 6 photometric parameters
    try:  # the pose block of the full inverse: the blur's trade-off with the pose (depth, scale) included
        cov6: Array = (s2 * np.linalg.pinv(J.T @ J)[:6, :6]).astype(np.float64)
    except np.linalg.LinAlgError:
        cov6 = np.full((6, 6), np.inf)
    return PhotometricFit(
        T,
        float(np.sqrt(blur[0])),
        float(blur[1]),
        float(np.sqrt(ev.cost / n)),
        n,
        iterations,
        converged,
        cov6,
        0.5 * initial_cost / n,
        0.5 * ev.cost / n,
    )


_BLUR_LO = np.zeros(2)
_BLUR_HI = np.array([MAX_BLUR_PX**2, MAX_SPREAD])


def _bounded_step(JTJ: Array, g: Array, lam: float, blur: Array) -> Array:
    """(8,) Marquardt-damped Gauss-Newton step (:func:`exocal.estimation.lm.marquardt_step`) for the normal
    matrix ``JTJ`` and ``g = J^T (image - model)``; a blur parameter at a bound that the step would cross
    is held there (left out of the solve), so the other parameters get their proper step."""
    free = np.ones(8, dtype=bool)
    step = np.zeros(8)
    for _ in range(3):
        step = np.zeros(8)
        step[free] = marquardt_step(JTJ[np.ix_(free, free)], -g[free], lam)
        b_new = blur + step[6:]
        out = ((blur <= _BLUR_LO) & (b_new < _BLUR_LO)) | ((blur >= _BLUR_HI) & (b_new > _BLUR_HI))
        if not out.any():
            break
        free[6:] &= ~out
    return step


@dataclass(frozen=True)
class _Evaluation:
    residual: Array  # (N,) [DN] image - model over the mask
    coef: Array  # (6,) offset and gain, each linear over the board
    samples: np.ndarray  # (h s, w s) the print at every sample (unblurred)
    lens: np.ndarray  # (h, w) the lens-blurred, pixel-integrated print (before the pixel-level spread)
    model: np.ndarray  # (h, w) the model (0..1)
    design: Array  # (N, 6) the linear offset/gain columns at this model

    @property
    def cost(self) -> float:
        return float(self.residual @ self.residual)


def _spread(img: np.ndarray, a: float) -> np.ndarray:
    """(h, w) image through the 3-tap pixel-level kernel [a, 1 - 2a, a] along each axis."""
    if a <= 0.0:
        return img
    k = np.array([a, 1.0 - 2.0 * a, a], dtype=np.float64)
    return np.asarray(cv2.sepFilter2D(img, -1, k, k, borderType=cv2.BORDER_REPLICATE), dtype=np.float64)


class PhotometricModel:
    """The pixels fitted (the board and a separation's width of white around it) and their model."""

    def __init__(self, img: Array, origin_px: tuple[int, int], T0: Array, K: Array, d: Array, spec: BoardSpec):
        self.model = BoardRenderer(spec, origin_px, (img.shape[0], img.shape[1]), K, d)
        w_m, h_m = boards.extent_m(spec)
        margin = MARGIN_SEPARATIONS * boards.gap_m(spec)
        bx, by = self.model.board_xy(T0, self.model.cx, self.model.cy)
        mask = (np.abs(bx) < w_m / 2 + margin) & (np.abs(by) < h_m / 2 + margin)
        b = 4  # keep off the patch border (blur kernels)
        mask[:b], mask[-b:], mask[:, :b], mask[:, -b:] = False, False, False, False
        self.mask = mask
        self.pixels = img[mask]
        yy, xx = np.nonzero(mask)
        self.cxm, self.cym = self.model.cx[mask], self.model.cy[mask]
        self.xn = (xx - xx.mean()) / max(img.shape[1], 1)
        self.yn = (yy - yy.mean()) / max(img.shape[0], 1)

    def design(self, m: Array) -> Array:
        """(N, 6) the linear offset/gain columns (each linear over the board) at model values ``m`` (N,)."""
        return np.column_stack([np.ones_like(m), self.xn, self.yn, m, m * self.xn, m * self.yn])

    def _blurred(self, samples: np.ndarray, lens_var: float, spread: float) -> tuple[np.ndarray, np.ndarray]:
        lens = self.model.pixels(samples, float(np.sqrt(max(lens_var, 0.0))))
        return lens, _spread(lens, spread)

    def evaluate(self, T: Array, blur: Array) -> _Evaluation:
        """The model at pose ``T`` and ``blur`` = [lens variance (px^2), pixel spread a]."""
        samples = self.model.samples(T)
        lens, m = self._blurred(samples, blur[0], blur[1])
        D = self.design(m[self.mask])
        coef = np.asarray(np.linalg.lstsq(D, self.pixels, rcond=None)[0], dtype=np.float64)
        return _Evaluation(self.pixels - D @ coef, coef, samples, lens, m, D)

    def jacobian(self, T: Array, blur: Array, ev: _Evaluation) -> Array:
        """(N, 8) d model / d [rot local (rad), pos (m), lens variance (px^2), pixel spread]: the model
        moves with the board (d model = -grad(model) . d n, the gradient of the blurred, area-sampled
        print with respect to the normalised image coordinates n, and the motion of the board point
        seen at each pixel centre); the blurs by finite differences; all projected off the span of the
        linear offset/gain columns, which are re-solved at every evaluation (variable projection)."""
        gain = ev.coef[3] + ev.coef[4] * self.xn + ev.coef[5] * self.yn
        sigma = float(np.sqrt(max(blur[0], 0.0)))
        gnx, gny = self.model.gradient_samples(T)
        gx = _spread(self.model.pixels(gnx, sigma), blur[1])[self.mask]
        gy = _spread(self.model.pixels(gny, sigma), blur[1])[self.mask]
        du, dv = self.model.motion(T, self.cxm, self.cym)
        J_pose = -(gx[:, None] * du + gy[:, None] * dv) * gain[:, None]
        # the lens blur enters as its variance: the model moves linearly with it even at no blur
        v_hi, v_lo = min(blur[0] + BLUR_VAR_STEP_PX2, MAX_BLUR_PX**2), max(blur[0] - BLUR_VAR_STEP_PX2, 0.0)
        hi = self._blurred(ev.samples, v_hi, blur[1])[1][self.mask]
        lo = self._blurred(ev.samples, v_lo, blur[1])[1][self.mask]
        a_hi, a_lo = min(blur[1] + SPREAD_STEP, MAX_SPREAD), max(blur[1] - SPREAD_STEP, 0.0)
        s_hi, s_lo = _spread(ev.lens, a_hi)[self.mask], _spread(ev.lens, a_lo)[self.mask]
        J = np.column_stack(
            [J_pose, (hi - lo) / max(v_hi - v_lo, 1e-12) * gain, (s_hi - s_lo) / max(a_hi - a_lo, 1e-12) * gain]
        )
        # the offset/gain are re-solved at every evaluation (variable projection): what they can absorb
        # (a blur also lowers the contrast) is no change of the residual
        return J - ev.design @ np.linalg.lstsq(ev.design, J, rcond=None)[0]
