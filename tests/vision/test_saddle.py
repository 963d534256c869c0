"""saddle: refine_saddles equals its straightforward form (the same arithmetic written with
temporaries, before the in-place version) bit for bit, on seeded synthetic X-junctions."""

from __future__ import annotations

import numpy as np
import pytest

from exocal.geometry.se3 import Array
from exocal.vision import saddle


def _reference_refine_saddles(
    gray: np.ndarray, corners_px: Array, half_px: Array | float, max_shift_px: float = 2.0
) -> tuple[Array, np.ndarray]:
    img = np.asarray(gray)
    start = np.asarray(corners_px, dtype=np.float64).reshape(-1, 2)
    n = len(start)
    half = np.broadcast_to(np.maximum(np.asarray(half_px, dtype=np.float64), 2.0), (n,)).copy()
    out, ok = start.copy(), np.zeros(n, dtype=bool)
    h, w = img.shape[:2]
    for size in np.unique(np.ceil(half).astype(int)):
        sel = np.flatnonzero(np.ceil(half).astype(int) == size)
        r = int(size) + 2
        offs = np.arange(-r, r + 1)
        grid_y, grid_x = np.meshgrid(offs, offs, indexing="ij")
        ox, oy = grid_x.reshape(-1).astype(np.float64), grid_y.reshape(-1).astype(np.float64)
        centre = np.rint(start[sel]).astype(int)
        inside = (centre[:, 0] - r >= 0) & (centre[:, 0] + r < w) & (centre[:, 1] - r >= 0) & (centre[:, 1] + r < h)
        sel, centre = sel[inside], centre[inside]
        if len(sel) == 0:
            continue
        vals = img[centre[:, 1:2] + grid_y.reshape(1, -1), centre[:, 0:1] + grid_x.reshape(1, -1)].astype(np.float64)
        design = np.stack([ox * ox, ox * oy, oy * oy, ox, oy, np.ones_like(ox)], axis=-1)
        products = (design[:, :, None] * design[:, None, :]).reshape(len(ox), 36)
        c0 = centre.astype(np.float64)
        p = start[sel].copy()
        good = np.ones(len(sel), dtype=bool)
        sigma2 = (half[sel] / 2.0)[:, None] ** 2
        half2 = half[sel][:, None] ** 2
        for _ in range(saddle.MAX_ITERATIONS):
            delta = p - c0
            dx, dy = ox[None, :] - delta[:, 0:1], oy[None, :] - delta[:, 1:2]
            rr = dx**2 + dy**2
            wgt = np.exp(-0.5 * rr / sigma2) * (rr <= half2)
            normal = (wgt @ products).reshape(-1, 6, 6)
            rhs = (wgt * vals) @ design
            coef = np.linalg.solve(normal + 1e-9 * np.eye(6), rhs[..., None])[..., 0]
            a, b, c, d, e = (coef[:, k] for k in range(5))
            H = np.stack([np.stack([2 * a, b], -1), np.stack([b, 2 * c], -1)], -2)
            det = np.linalg.det(H)
            good &= -det > saddle.MIN_SADDLE_RATIO * np.sum(H**2, axis=(1, 2)) / 2.0
            step = np.zeros_like(p)
            step[good] = -np.linalg.solve(H[good], np.stack([d, e], -1)[good][..., None])[..., 0] - delta[good]
            step = np.clip(step, -1.0, 1.0)
            p = p + step
            good &= np.linalg.norm(p - start[sel], axis=1) <= max_shift_px
            if np.all(np.abs(step[good]) < saddle.CONVERGED_PX):
                break
        out[sel[good]] = p[good]
        ok[sel[good]] = True
    return out, ok


def _x_junctions(rng: np.random.Generator, n: int, shape: tuple[int, int] = (240, 320)) -> tuple[np.ndarray, Array]:
    """uint8 image of ``n`` blurred chessboard X-junctions (random angle, contrast, sub-pixel position) on a
    grid, one flat patch and one junction at the border; and their (n + 2, 2) [px] true positions."""
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.full(shape, 128.0)
    cols = int(np.ceil(np.sqrt(n)))
    pts = []
    for k in range(n):
        cx = (k % cols + 0.5) * w / cols + rng.uniform(-0.5, 0.5)
        cy = (k // cols + 0.5) * h / cols + rng.uniform(-0.5, 0.5)
        a = rng.uniform(0, np.pi)
        u = (xx - cx) * np.cos(a) + (yy - cy) * np.sin(a)
        v = -(xx - cx) * np.sin(a) + (yy - cy) * np.cos(a)
        box = (np.abs(xx - cx) < w / cols / 2) & (np.abs(yy - cy) < h / cols / 2)
        blur = rng.uniform(0.5, 1.5)
        lo, hi = rng.uniform(20, 70), rng.uniform(170, 240)
        pattern = lo + (hi - lo) * 0.5 * (1.0 + np.tanh(u / blur) * np.tanh(v / blur))
        img[box] = pattern[box]
        pts.append((cx, cy))
    pts += [(5.0, 5.0), (w - 2.0, h / 2.0)]  # a flat patch and a window past the border
    img += rng.normal(0.0, 1.5, shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), np.array(pts)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_refine_saddles_equals_the_straightforward_form(seed: int) -> None:
    rng = np.random.default_rng(seed)
    img, truth = _x_junctions(rng, 30)
    start = truth + rng.uniform(-1.0, 1.0, truth.shape)
    half = rng.choice([2.0, 3.5, 5.0, 6.2, 8.0], len(start))  # window sizes in groups
    for h in (half, 4.0):
        out, ok = saddle.refine_saddles(img, start, h)
        ref_out, ref_ok = _reference_refine_saddles(img, start, h)
        np.testing.assert_array_equal(ok, ref_ok)
        np.testing.assert_array_equal(out, ref_out)
        assert ok.sum() >= 25 and not ok[-2:].any()  # the junctions refine; flat and border keep the start
