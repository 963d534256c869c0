"""Marker edges located by fitting a blurred model of the print across them (the neighbour's print included).

The gradient stage of :mod:`exocal.vision.corners` takes each edge at the centroid of the positive
intensity gradient across it. On a board whose markers sit close together (a grid board's separation,
a ChArUco marker's margin in its white square) the white gap beyond an edge is only a few pixels wide:
the blurred dark print on its far side cuts the right tail of the edge's gradient, and the centroid
moves into the marker. Measured on the sim's 1080p renders (markers 35-65 px, gap 0.1 marker): the
edges facing a neighbour sat -0.017 px (0.5 px blur), -0.10 px (1.0 px) and -0.29 px (1.5 px) inside
the truth, the outer edges of the board (wide quiet zone) within +-0.01 px; small markers most
(docs/benchmarks.md, "Inward corner offset"). The corners move into their markers by the sum of
both edges' shifts: the markers look smaller than they are.

Here each edge's profiles (sampled along it, averaged) are fitted with what a linear camera records of
the print across the edge, blurred by a Gaussian of unknown width ``sigma``:

    p(s) = lo + A * Phi((s - e) / sigma) - B * Phi((s - e - g) / sigma) + C * Phi((e - w - s) / sigma)

``s`` [px] along the outward normal, ``e`` the edge, ``g`` the white gap to the next dark print (prior
from the board's geometry, fitted), ``w`` the marker's border cell (the marker's inner bits beyond it
are white where ``C`` > 0); lo, A, B, C enter linearly (solved per step). With B and C free the same
model fits an edge with no print beyond it (B = 0: the quiet zone). The edge moves by ``e`` when the
fit is clean; otherwise it keeps the gradient stage's position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from exocal.geometry.se3 import Array
from exocal.vision.remap import remap_rows

#: Samples along each edge (fractions 0.12-0.88 of it), averaged into one profile per edge.
MODEL_SAMPLES = 24
#: Profile step [px] across the edge.
MODEL_STEP_PX = 0.25
#: The profile reaches this far [px] past the far side of the gap, and at most half the border cell
#: (but at least MODEL_MIN_INSIDE_PX) into the marker.
MODEL_BEYOND_GAP_PX = 2.5
MODEL_MAX_INSIDE_PX = 3.0
MODEL_MIN_INSIDE_PX = 1.5
#: Gauss-Newton steps on (e, sigma, g), the prior's 1-sigma on the gap [px] (its geometric value is
#: only approximate under perspective), and the start blur [px].
MODEL_ITERATIONS = 8
GAP_PRIOR_PX = 0.5
START_SIGMA_PX = 0.8
START_BOX_PX = 0.5
#: A fit is used when its edge move is at most this [px], its blur within the bounds [px], and its
#: contrast at least MODEL_MIN_CONTRAST_DN.
MODEL_MAX_SHIFT_PX = 0.6
MODEL_SIGMA_BOUNDS_PX = (0.15, 3.0)
MODEL_MIN_CONTRAST_DN = 20.0
#: The print across the gap counts only where the fit finds it: B at least this fraction of the edge's
#: contrast A (an outer edge facing the quiet zone has B ~ 0, an edge facing a neighbour B ~ A).
MIN_PRINT_FRACTION = 0.25


def refine_edge_model(
    gray: np.ndarray, quads_px: Array, cells: int, gap_fraction: float, centroid_offsets_px: Array
) -> tuple[Array, np.ndarray, Array]:
    """(M, 4, 2) [px] corners (ArUco order) with each edge moved to its model fit.

    Returns the corners, a (M, 4) bool mask of the edges that moved, and the (M, 4) moves [px] along each
    edge's outward normal (0 where the fit was not used). ``cells``: marker side in bits with the border;
    ``gap_fraction``: white gap to the next dark print / marker length.
    """
    q = np.asarray(quads_px, dtype=np.float64).reshape(-1, 4, 2)
    m = len(q)
    if m == 0:
        return q.copy(), np.zeros((0, 4), dtype=bool), np.zeros((0, 4))
    a, b = q, np.roll(q, -1, axis=1)  # edge i runs from corner i to corner i + 1
    vec = b - a
    length = np.linalg.norm(vec, axis=2)  # (M, 4)
    d = vec / np.maximum(length, 1e-9)[..., None]
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    centre = q.mean(axis=1, keepdims=True)
    n[np.sum(n * ((a + b) / 2.0 - centre), axis=2) < 0] *= -1.0  # outward
    across = 0.5 * (np.roll(length, 1, axis=1) + np.roll(length, -1, axis=1))  # (M, 4) marker size along n
    gap0 = gap_fraction * across
    cell = across / cells
    inside = np.clip(0.5 * cell, MODEL_MIN_INSIDE_PX, MODEL_MAX_INSIDE_PX)
    s_max = float(np.max(gap0)) + MODEL_BEYOND_GAP_PX
    s = np.arange(-float(np.max(inside)), s_max + 1e-9, MODEL_STEP_PX)  # (S,) one grid; rows masked below
    t = np.linspace(0.12, 0.88, MODEL_SAMPLES)
    base = a[:, :, None, :] + t[None, None, :, None] * vec[:, :, None, :]  # (M, 4, T, 2)
    map_x = (base[..., 0, None] + s * n[:, :, None, None, 0]).astype(np.float32).reshape(-1, len(s))
    map_y = (base[..., 1, None] + s * n[:, :, None, None, 1]).astype(np.float32).reshape(-1, len(s))
    prof = remap_rows(gray, map_x, map_y).astype(np.float64).reshape(m * 4, MODEL_SAMPLES, len(s)).mean(axis=1)
    use = (s[None, :] >= -inside.reshape(-1, 1)) & (s[None, :] <= (gap0.reshape(-1, 1) + MODEL_BEYOND_GAP_PX))
    fit = fit_profiles(prof, s, use, gap0.reshape(-1), cell.reshape(-1))
    bias = centroid_bias(fit, cell.reshape(-1), centroid_offsets_px)
    good = fit.good & (np.abs(fit.e) <= MODEL_MAX_SHIFT_PX) & (fit.sigma >= MODEL_SIGMA_BOUNDS_PX[0])
    good &= (fit.sigma <= MODEL_SIGMA_BOUNDS_PX[1]) & (fit.coef[:, 1] >= MODEL_MIN_CONTRAST_DN)
    good &= np.abs(bias) <= MODEL_MAX_SHIFT_PX
    good = good.reshape(m, 4) & (length >= 4.0)
    shift = np.where(good, -bias.reshape(m, 4), 0.0)
    return move_edges(q, n, shift), good, shift


def centroid_bias(fit: ProfileFit, cell_px: Array, offsets_px: Array) -> Array:
    """(R,) [px] how far the gradient centroid over ``offsets_px`` (S,) (the gradient stage's samples across
    the edge, centred on it) sits from the edge because of the print around it: the centroid of the fitted
    model minus that of the same edge alone (lo + A Phi only). The model's errors of shape (its PSF is
    Gaussian, the camera's need not be) enter this difference only through the neighbours' small terms."""
    s = np.asarray(offsets_px, dtype=np.float64)
    s_mid = 0.5 * (s[:-1] + s[1:])
    X = _basis(s, fit.e, fit.sigma, fit.g, cell_px, fit.box)  # (R, S, 4)
    coef = fit.coef.copy()
    a = np.maximum(coef[:, 1], 1e-9)
    coef[:, 2] = np.where(coef[:, 2] >= MIN_PRINT_FRACTION * a, coef[:, 2], 0.0)  # print across the gap
    coef[:, 3] = 0.0  # the inner bits: fitted, not corrected (see the module docstring)
    full = np.einsum("rsi,ri->rs", X, coef)
    alone = np.einsum("rsi,ri->rs", X[..., :2], coef[:, :2])

    def centroid(p: Array) -> Array:
        grad = np.clip(np.diff(p, axis=1), 0.0, None)
        return (grad * s_mid).sum(axis=1) / np.maximum(grad.sum(axis=1), 1e-12)

    return centroid(full) - centroid(alone)


def move_edges(quads_px: Array, normal: Array, shift_px: Array) -> Array:
    """(M, 4, 2) corners after moving each edge i (corner i to i + 1) of (M, 4, 2) quads by (M, 4) ``shift_px``
    along its (M, 4, 2) unit ``normal``: corner i is the meeting point of the moved edges i - 1 and i."""
    c = np.asarray(quads_px, dtype=np.float64)
    rhs_i = np.sum(normal * c, axis=2) + shift_px  # edge i passes through corner i
    n_prev, rhs_prev = np.roll(normal, 1, axis=1), np.roll(np.sum(normal * np.roll(c, -1, axis=1), axis=2), 1, axis=1)
    rhs_prev = rhs_prev + np.roll(shift_px, 1, axis=1)  # edge i - 1 passes through corner i too
    A = np.stack([n_prev, normal], axis=2)  # (M, 4, 2, 2)
    det = np.linalg.det(A)
    bad = np.abs(det) < 1e-9
    A[bad] = np.eye(2)
    out = np.linalg.solve(A, np.stack([rhs_prev, rhs_i], axis=2)[..., None])[..., 0]
    return np.where(bad[..., None], c, out)


def edge_response(u: Array, sigma: Array, box: Array) -> Array:
    """The camera's response to a unit step at u = 0 [px]: a box of width ``box`` [px] (the pixel and any
    texture filter) convolved with a Gaussian of ``sigma`` [px]; ``box`` -> 0 gives ``Phi(u / sigma)``."""
    b = np.maximum(box, 1e-3)

    def integral(x: Array) -> Array:  # the antiderivative of Phi(x / sigma)
        return x * ndtr(x / sigma) + sigma * np.exp(-0.5 * (x / sigma) ** 2) / np.sqrt(2.0 * np.pi)

    return (integral(u + 0.5 * b) - integral(u - 0.5 * b)) / b


def _basis(s: Array, e: Array, sigma: Array, g: Array, w: Array, box: Array) -> Array:
    """(R, S, 4) the model's columns [1, edge, -far print, inner bits] at offsets ``s`` (S,)."""
    z = s[None, :]
    sg, bx = sigma[:, None], box[:, None]
    edge = edge_response(z - e[:, None], sg, bx)
    far = edge_response(z - e[:, None] - g[:, None], sg, bx)
    inner = edge_response(e[:, None] - w[:, None] - z, sg, bx)
    return np.stack([np.ones_like(edge), edge, -far, inner], axis=2)


def _solve_linear(X: Array, y: Array, wt: Array) -> tuple[Array, Array]:
    """Per row the least-squares (lo, A, B, C) of (R, S, 4) columns to (R, S) data with (R, S) weights, and
    the (R, S) residuals; a tiny ridge keeps unused columns (a print that is not there) at 0."""
    Xw = X * wt[..., None]
    N = np.einsum("rsi,rsj->rij", Xw, X) + 1e-6 * np.eye(X.shape[2])
    coef = np.linalg.solve(N, np.einsum("rsi,rs->ri", Xw, y)[..., None])[..., 0]
    return coef, (y - np.einsum("rsi,ri->rs", X, coef)) * wt


@dataclass(frozen=True)
class ProfileFit:
    """Per profile (R rows): edge offset ``e``, blur ``sigma``, gap ``g`` [px], (R, 4) (lo, A, B, C) [DN], ``good``."""

    e: Array
    sigma: Array
    g: Array
    box: Array
    coef: Array
    good: np.ndarray


def fit_profiles(prof: Array, s: Array, use: np.ndarray, gap0_px: Array, cell_px: Array) -> ProfileFit:
    """Fit the module's model to (R, S) profiles sampled at (S,) offsets ``s`` [px] where ``use`` (R, S).

    ``gap0_px`` (R,): prior gap; ``cell_px`` (R,): border cell width. Variable projection: Gauss-Newton on
    (e, sigma, g) with finite-difference derivatives, (lo, A, B, C) solved at each step. Returns (R,) edge
    offsets e [px], blurs sigma [px], contrasts A [DN], and a bool mask of finite fits.
    """
    r = len(prof)
    wt = use.astype(np.float64)
    theta = np.stack(
        [np.zeros(r), np.full(r, START_SIGMA_PX), np.asarray(gap0_px, dtype=np.float64), np.full(r, START_BOX_PX)],
        axis=1,
    )
    w_prior = 1.0 / GAP_PRIOR_PX
    steps = np.full(theta.shape[1], 1e-4)

    def residual(th: Array) -> tuple[Array, Array]:
        coef, res = _solve_linear(_basis(s, th[:, 0], th[:, 1], th[:, 2], cell_px, np.abs(th[:, 3])), prof, wt)
        prior = (w_prior * (th[:, 2] - gap0_px))[:, None]
        return np.concatenate([res, prior], axis=1), coef

    lam = np.full(r, 1e-3)
    f, coef = residual(theta)
    cost = np.sum(f**2, axis=1)
    for _ in range(MODEL_ITERATIONS):
        J = np.empty((r, f.shape[1], theta.shape[1]))
        for k in range(theta.shape[1]):
            th = theta.copy()
            th[:, k] += steps[k]
            J[:, :, k] = (residual(th)[0] - f) / steps[k]
        H = np.einsum("rsi,rsj->rij", J, J)
        grad = np.einsum("rsi,rs->ri", J, f)
        Hd = H + lam[:, None, None] * (
            np.eye(theta.shape[1]) * np.maximum(np.diagonal(H, axis1=1, axis2=2), 1e-9)[:, None, :]
        )
        step = -np.linalg.solve(Hd, grad[..., None])[..., 0]
        trial = theta + step
        trial[:, 1] = np.clip(trial[:, 1], 0.5 * MODEL_SIGMA_BOUNDS_PX[0], 2.0 * MODEL_SIGMA_BOUNDS_PX[1])
        f_t, coef_t = residual(trial)
        cost_t = np.sum(f_t**2, axis=1)
        better = cost_t < cost
        theta = np.where(better[:, None], trial, theta)
        f = np.where(better[:, None], f_t, f)
        coef = np.where(better[:, None], coef_t, coef)
        cost = np.where(better, cost_t, cost)
        lam = np.where(better, lam * 0.3, lam * 10.0)
    good = np.all(np.isfinite(theta), axis=1) & np.all(np.isfinite(coef), axis=1)
    return ProfileFit(theta[:, 0], theta[:, 1], theta[:, 2], np.abs(theta[:, 3]), coef, good)
