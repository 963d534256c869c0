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


def refine_saddles(
    gray: np.ndarray, corners_px: Array, half_px: Array | float, max_shift_px: float = 2.0
) -> tuple[Array, np.ndarray]:
    """(N, 2) [px] refined corners and (N,) bool "refined" (False: the start point was kept).

    ``half_px`` (scalar or (N,)) is each window's half-size [px] (at least 2).
    """
    img = np.asarray(gray, dtype=np.float64)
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
        ox, oy = grid_x.reshape(-1), grid_y.reshape(-1)
        centre = np.rint(start[sel]).astype(int)
        inside = (centre[:, 0] - r >= 0) & (centre[:, 0] + r < w) & (centre[:, 1] - r >= 0) & (centre[:, 1] + r < h)
        sel, centre = sel[inside], centre[inside]
        if len(sel) == 0:
            continue
        xs = centre[:, 0:1] + ox[None, :]  # (n, P) pixel centres
        ys = centre[:, 1:2] + oy[None, :]
        vals = img[ys, xs]
        p = start[sel].copy()
        good = np.ones(len(sel), dtype=bool)
        for _ in range(MAX_ITERATIONS):
            dx, dy = xs - p[:, 0:1], ys - p[:, 1:2]
            sigma = half[sel][:, None] / 2.0
            rr = dx**2 + dy**2
            wgt = np.exp(-0.5 * rr / sigma**2) * (rr <= half[sel][:, None] ** 2)
            A = np.stack([dx * dx, dx * dy, dy * dy, dx, dy, np.ones_like(dx)], axis=-1)  # (n, P, 6)
            Aw = A * wgt[..., None]
            normal = np.einsum("npi,npj->nij", Aw, A)
            rhs = np.einsum("npi,np->ni", Aw, vals)
            coef = np.linalg.solve(normal + 1e-9 * np.eye(6), rhs[..., None])[..., 0]
            a, b, c, d, e = (coef[:, k] for k in range(5))
            H = np.stack([np.stack([2 * a, b], -1), np.stack([b, 2 * c], -1)], -2)  # (n, 2, 2)
            det = np.linalg.det(H)
            good &= -det > MIN_SADDLE_RATIO * np.sum(H**2, axis=(1, 2)) / 2.0
            step = np.zeros_like(p)
            step[good] = -np.linalg.solve(H[good], np.stack([d, e], -1)[good][..., None])[..., 0]
            step = np.clip(step, -1.0, 1.0)
            p = p + step
            good &= np.linalg.norm(p - start[sel], axis=1) <= max_shift_px
            if np.all(np.abs(step[good]) < CONVERGED_PX):
                break
        out[sel[good]] = p[good]
        ok[sel[good]] = True
    return out, ok
