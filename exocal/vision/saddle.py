"""Sub-pixel chessboard corners: the saddle point of a weighted quadratic fit to the intensity.

Around an inner chessboard corner the print is an X-junction, point-symmetric about the corner;
a symmetric lens blur and the pixels' area integration keep that symmetry. A quadratic surface
``I = a x^2 + b x y + c y^2 + d x + e y + f`` fitted by weighted least squares over a window
centred on the true corner therefore has no linear terms (the odd moments of a point-symmetric
function vanish), so its saddle ``-[[2a, b], [b, 2c]]^-1 [d, e]`` lies at the centre: the true
corner is the fixed point of "fit, move the window to the saddle, repeat". Gaussian weights
(``sigma = half / 2``, cut at ``half``) are centred on the current estimate, so the window moves
continuously (sub-pixel), not by whole pixels.

The window must stay inside the corner's four squares: ``half`` is chosen by the caller from the
white margin around the markers (see :mod:`exocal.vision.charuco`). A fit whose Hessian is not a
saddle, or that moves more than ``max_shift_px`` from the start, keeps the start point.
"""

from __future__ import annotations

import numpy as np

from exocal.geometry.se3 import Array

MAX_ITERATIONS = 20
#: Stop when every corner moved less than this [px].
CONVERGED_PX = 1e-4
#: The Hessian's determinant relative to its squared norm below this is no clear saddle.
MIN_SADDLE_RATIO = 0.05
#: Added to the normal equations' diagonal (a flat patch still solves).
_RIDGE = 1e-9 * np.eye(6)
#: The Hessian [[2a, b], [b, 2c]] of the quadratic's coefficients (a, b, c, d, e, f), row-major.
_H_TERMS = np.array([0, 1, 1, 2])
_H_SCALE = np.array([2.0, 1.0, 1.0, 2.0])


def refine_saddles(
    gray: np.ndarray, corners_px: Array, half_px: Array | float, max_shift_px: float = 2.0
) -> tuple[Array, np.ndarray]:
    """(N, 2) [px] refined corners and (N,) bool "refined" (False: the start point was kept).

    ``half_px`` (scalar or (N,)) is each window's half-size [px] (at least 2).

    The quadratic is fitted in pixel offsets from each corner's fixed integer window centre, not from
    the moving estimate: a quadratic surface fitted by least squares does not depend on where the
    coordinates' origin is (only the weights move with the estimate), so the saddle is the same
    (to ~1e-9 px), and the design matrix and its products are shared by every corner of a window
    size: each iteration is two small matrix products and a 6x6 solve per corner.
    """
    img = np.asarray(gray)
    start = np.asarray(corners_px, dtype=np.float64).reshape(-1, 2)
    n = len(start)
    half = np.broadcast_to(np.maximum(np.asarray(half_px, dtype=np.float64), 2.0), (n,)).copy()
    out = start.copy()
    ok = np.zeros(n, dtype=bool)
    h, w = img.shape[:2]
    for size in np.unique(np.ceil(half).astype(int)):
        sel = np.flatnonzero(np.ceil(half).astype(int) == size)
        r = int(size) + 2  # pixel window radius: the Gaussian window may move 2 px inside it
        offs = np.arange(-r, r + 1)
        grid_y, grid_x = np.meshgrid(offs, offs, indexing="ij")
        ox, oy = grid_x.reshape(-1).astype(np.float64), grid_y.reshape(-1).astype(np.float64)
        centre = np.rint(start[sel]).astype(int)
        inside = (centre[:, 0] - r >= 0) & (centre[:, 0] + r < w) & (centre[:, 1] - r >= 0) & (centre[:, 1] + r < h)
        sel, centre = sel[inside], centre[inside]
        if len(sel) == 0:
            continue
        vals = img[centre[:, 1:2] + grid_y.reshape(1, -1), centre[:, 0:1] + grid_x.reshape(1, -1)].astype(np.float64)
        design = np.stack([ox * ox, ox * oy, oy * oy, ox, oy, np.ones_like(ox)], axis=-1)  # (P, 6), in offsets
        products = (design[:, :, None] * design[:, None, :]).reshape(len(ox), 36)  # (P, 36)
        c0 = centre.astype(np.float64)
        p = start[sel].copy()
        good = np.ones(len(sel), dtype=bool)
        sigma2 = (half[sel] / 2.0)[:, None] ** 2
        half2 = half[sel][:, None] ** 2
        for _ in range(MAX_ITERATIONS):
            delta = p - c0  # the estimate in window offsets (exact)
            dx, dy = ox[None, :] - delta[:, 0:1], oy[None, :] - delta[:, 1:2]
            np.square(dx, out=dx)
            np.square(dy, out=dy)
            rr = np.add(dx, dy, out=dx)
            wgt = np.multiply(rr, -0.5, out=dy)
            wgt /= sigma2
            np.exp(wgt, out=wgt)
            wgt *= rr <= half2
            normal = (wgt @ products).reshape(-1, 6, 6)
            normal += _RIDGE
            wgt *= vals
            rhs = wgt @ design
            coef = np.linalg.solve(normal, rhs[..., None])[..., 0]
            H = (coef[:, _H_TERMS] * _H_SCALE).reshape(-1, 2, 2)  # (n, 2, 2): [[2a, b], [b, 2c]]
            det = np.linalg.det(H)
            good &= -det > MIN_SADDLE_RATIO * np.sum(H**2, axis=(1, 2)) / 2.0
            step = np.zeros_like(p)
            saddle = -np.linalg.solve(H[good], coef[good, 3:5, None])[..., 0]  # in offsets
            step[good] = saddle - delta[good]
            np.clip(step, -1.0, 1.0, out=step)
            p = p + step
            good &= np.linalg.norm(p - start[sel], axis=1) <= max_shift_px
            if np.all(np.abs(step[good]) < CONVERGED_PX):
                break
        out[sel[good]] = p[good]
        ok[sel[good]] = True
    return out, ok
