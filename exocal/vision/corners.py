"""Marker corners from straight-edge fits (more accurate than ``cornerSubPix``).

``cornerSubPix`` on the L-shaped corner of a marker is pulled ~0.2-0.3 px towards
the marker's inside even on ideal images (measured on supersampled synthetic
renders: median 0.24-0.30 px vs 0.04 px with edge fits). Here each marker edge
is located by the sub-pixel mid-level crossing of intensity profiles across it
(away from the corners), a line is fitted, and corners are the intersections of
neighbouring edge lines. With a symmetric blur the mid-level crossing of a
straight edge is the true edge. Profiles are kept shorter than the marker's
border cell and the gap to the next marker, so neighbours never enter them.

The detector's corners can be 2-3 px off at oblique views: OpenCV caps ``cornerSubPix``'s window at ~0.3
of a bit cell (``relativeCornerRefinmentWinSize``; 1-2 px here), so some corners stay where the contour
put them. A first-stage pass whose corners move
more than EDGE_MAX_SHIFT_PX from its start found the edges near its profiles' ends (biased: the quarter
means mix in the next cell), so it is redone once from its own corners; the marker is kept only when
that pass stays within EDGE_MAX_SHIFT_PX of the first (the lines are an edge, not something else).

A second stage starts from those corners and locates each edge by the
centroid of the positive intensity gradient across it (a +-1.5 px band), refits
the lines and intersects them again; it is more precise, but needs the good
start of the first stage (from cornerSubPix corners it sometimes rejects a
marker).

Measured corner errors (median / RMS / max, px) against the true projection,
MuJoCo renders of the example Panda pose list at 1080p (markers 36-57 px):
cornerSubPix 0.33 / 0.50 / 2.09; edge lines 0.044 / 0.070 / 0.44; both stages
0.023 / 0.033 / 0.10. YAM base boards at 1.2 m (markers ~31 px): cornerSubPix
0.55 / 0.62, edge lines 0.070 / 0.082, gradient stage 0.017 / 0.026 (median / RMS).
(An area-under-profile variant was tried and was worse on the MuJoCo renders.)
"""

from __future__ import annotations

import cv2
import numpy as np

from exocal.geometry.se3 import Array
from exocal.vision.edge_profiles import PROFILE_STEP_PX, mid_crossings, mid_crossings_all, profile_offsets
from exocal.vision.remap import remap_rows

#: Fraction of each edge (from both ends) skipped near the corners, where the L shape bends profiles.
CORNER_SKIP = 0.2
#: Profiles sampled per edge.
N_PROFILES = 21
MAX_HALF_PX = 3.0
#: Profile half-length as a fraction of the smaller of the border cell and the gap to a neighbour.
HALF_FRACTION = 0.8
MIN_HALF_PX = 1.0
#: First stage: the largest corner move [px] of one pass; a pass that moves more is redone from its own
#: corners once, and that pass must move less (measured on the re-rendered Panda sets: the first pass
#: moves < 1.71 px for 99 % of markers, up to 2.83 px; the redo of those > 2 px < 0.87 px).
EDGE_MAX_SHIFT_PX = 2.0
#: Second stage: half-width [px] of the band searched across each edge, samples along it,
#: and the largest move [px] from the first stage's corners that is accepted. The band reaches less far
#: towards a neighbouring marker (whose blurred edge, a negative gradient, pulls a wider band's centroid into
#: the marker); the third pass settles the smaller steps a narrower band takes. ``bench.bench_corner_bias``,
#: corner RMS [px] clean / 2 DN + 0.5 px blur / 1.0 px / 1.5 px blur: +-2 px, 2 passes 0.0212 / 0.0332 /
#: 0.1318 / 0.3386; +-1.5 px, 3 passes 0.0203 / 0.0239 / 0.1003 / 0.3225 (docs/benchmarks.md).
GRADIENT_HALF_PX = 1.5
GRADIENT_SAMPLES = 24
GRADIENT_MAX_SHIFT_PX = 1.5
GRADIENT_ITERATIONS = 3
_EDGE_T = np.linspace(CORNER_SKIP, 1.0 - CORNER_SKIP, N_PROFILES)  # profile positions along an edge
_GRADIENT_S = np.linspace(-GRADIENT_HALF_PX, GRADIENT_HALF_PX, 17)  # offsets across an edge [px]
_GRADIENT_S_MID = (_GRADIENT_S[:-1] + _GRADIENT_S[1:]) / 2.0
_GRADIENT_T = np.linspace(0.12, 0.88, GRADIENT_SAMPLES)
_NEXT, _PREV = np.array([1, 2, 3, 0]), np.array([3, 0, 1, 2])  # corner i + 1, corner i - 1
_LEFT = np.array([-1.0, 1.0])  # (x, y) -> (-x, y): with a swap, a quarter turn


def _fit_line(points: Array) -> tuple[Array, float]:
    """Total-least-squares line ``n . p = c`` through (N, 2) points; n unit."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    n = vt[1]
    return n, float(n @ c)


def refine_marker(gray: np.ndarray, corners_px: Array, half_px: float = MAX_HALF_PX) -> Array | None:
    """(4, 2) [px] corners (ArUco order) from edge-line intersections, or None when an edge is unclear
    or the fit does not settle (a pass moving more than EDGE_MAX_SHIFT_PX is redone once; the redo must not).

    One marker at a time (the reference of :func:`refine_edge_lines`, which does all markers at once).
    """
    img = _float_image(gray)
    c = np.asarray(corners_px, dtype=np.float64).reshape(4, 2)
    out = _marker_lines(img, c, half_px)
    if out is not None and _max_move(out, c) > EDGE_MAX_SHIFT_PX:
        again = _marker_lines(img, out, half_px)
        out = None if again is None or _max_move(again, out) > EDGE_MAX_SHIFT_PX else again
    return out


def _max_move(a: Array, b: Array) -> Array:
    """The largest corner distance [px] between (..., 4, 2) quads: (...)."""
    return np.max(np.linalg.norm(a - b, axis=-1), axis=-1)


def _marker_lines(img: np.ndarray, c: Array, half_px: float) -> Array | None:
    """One pass of :func:`refine_marker` from (4, 2) [px] corners: the edge-line intersections, None if unclear."""
    centre = c.mean(axis=0)
    s = np.arange(-half_px, half_px + 1e-9, PROFILE_STEP_PX)
    t = np.linspace(CORNER_SKIP, 1.0 - CORNER_SKIP, N_PROFILES)
    lines = []
    for i in range(4):
        a, b = c[i], c[(i + 1) % 4]
        d = (b - a) / np.linalg.norm(b - a)
        n = np.array([-d[1], d[0]])
        if n @ (0.5 * (a + b) - centre) < 0:
            n = -n  # outward: dark marker border inside, white outside
        p0 = a[None, :] + t[:, None] * (b - a)[None, :]  # (P, 2)
        xy = p0[:, None, :] + s[None, :, None] * n[None, None, :]  # (P, S, 2)
        prof = cv2.remap(img, xy[..., 0].astype(np.float32), xy[..., 1].astype(np.float32), cv2.INTER_LINEAR)
        off = mid_crossings(prof.astype(np.float64), s)
        ok = np.isfinite(off)
        if ok.sum() < N_PROFILES // 2:
            return None
        lines.append(_fit_line(p0[ok] + off[ok, None] * n[None, :]))
    out = np.zeros((4, 2))
    for i in range(4):
        (n1, c1), (n0, c0) = lines[i], lines[(i - 1) % 4]  # corner i joins edge i-1 and edge i
        try:
            out[i] = np.linalg.solve(np.array([n0, n1]), np.array([c0, c1]))
        except np.linalg.LinAlgError:
            return None
    return out


def profile_half_px(marker_px: float, cells: int, gap_fraction: float | None) -> float:
    """Profile half-length: inside the marker's border cell and the gap to a neighbour."""
    cell = marker_px / cells
    gap = marker_px * gap_fraction if gap_fraction else cell
    return float(np.clip(HALF_FRACTION * min(cell, gap), MIN_HALF_PX, MAX_HALF_PX))


def profile_half_all(marker_px: Array, cells: int, gap_fraction: float | None) -> Array:
    """:func:`profile_half_px` of (M,) marker sides [px] at once (the same float64 operations)."""
    side = np.asarray(marker_px, dtype=np.float64)
    cell = side / cells
    gap = side * gap_fraction if gap_fraction else cell
    return np.clip(HALF_FRACTION * np.minimum(cell, gap), MIN_HALF_PX, MAX_HALF_PX)


def refine_corners(
    gray: np.ndarray, corners_px: Array, cells: int, gap_fraction: float | None = None
) -> tuple[Array, np.ndarray]:
    """Both stages: edge lines (:func:`refine_edge_lines`), then gradient centroids (:func:`refine_gradient`).

    Returns (corners (M, 4, 2) [px], refined (M,) bool); markers whose edges
    are unclear keep their input corners.
    """
    lines, ok = refine_edge_lines(gray, corners_px, cells, gap_fraction)
    if ok.any():
        grad, ok2 = refine_gradient(gray, lines[ok])
        lines[ok] = np.where(ok2[:, None, None], grad, lines[ok])
    return lines, ok


def refine_gradient(gray: np.ndarray, corners_px: Array) -> tuple[Array, np.ndarray]:
    """Second stage on (M, 4, 2) [px] corners; returns the corners and a (M,) mask of refined markers."""
    img = gray  # sampled as float32 where the profiles reach (remap_rows)
    orig = np.array(corners_px, dtype=np.float64).reshape(-1, 4, 2)
    if len(orig) == 0:
        return orig, np.zeros(0, dtype=bool)
    quads, ok = orig.copy(), np.ones(len(orig), dtype=bool)
    for _ in range(GRADIENT_ITERATIONS):
        quads, ok_i = _fit_edges(img, np.where(ok[:, None, None], quads, orig))
        ok &= ok_i
    ok &= _max_move(quads, orig) <= GRADIENT_MAX_SHIFT_PX
    return np.where(ok[:, None, None], quads, orig), ok


def _fit_edges(gray: np.ndarray, quads: Array) -> tuple[Array, np.ndarray]:
    """(M, 4, 2) corners from the border edges of (M, 4, 2) [px] quads, and a (M,) bool mask of clean fits."""
    m = len(quads)
    a = quads
    b = quads[:, _NEXT]  # edge i runs from corner i to corner i + 1
    vec = b - a  # (M, 4, 2)
    length = np.linalg.norm(vec, axis=2)
    ok = np.all(length >= 4.0, axis=1)
    d = vec / np.maximum(length, 1e-9)[..., None]
    n = d[..., ::-1] * _LEFT  # (-d_y, d_x)
    center = quads.mean(axis=1, keepdims=True)
    flip = np.sum(n * ((a + b) / 2.0 - center), axis=2) < 0
    n[flip] *= -1.0  # outward normal: dark marker border inside, white outside
    s, s_mid, t = _GRADIENT_S, _GRADIENT_S_MID, _GRADIENT_T
    base = a[:, :, None, :] + t[None, None, :, None] * vec[:, :, None, :]  # (M, 4, T, 2)
    # (M, 4, T, S) sample points, x and y apart
    map_x = _sample_map(base[..., 0, None], s * n[:, :, None, None, 0])
    map_y = _sample_map(base[..., 1, None], s * n[:, :, None, None, 1])
    prof32 = remap_rows(gray, map_x, map_y).reshape(m, 4, GRADIENT_SAMPLES, len(s))
    prof = prof32.astype(np.float64)
    grad = np.diff(prof, axis=3)
    np.clip(grad, 0.0, None, out=grad)
    w = grad.sum(axis=3)
    # float32 extremes are the float64 extremes (the conversion is exact and monotone)
    contrast = prof32.max(axis=3).astype(np.float64) - prof32.min(axis=3).astype(np.float64)
    good = (w > 1e-6) & (contrast > 20.0)  # (M, 4, T)
    ok &= np.all(good.sum(axis=2) >= GRADIENT_SAMPLES // 2, axis=1)
    offset = (grad * s_mid).sum(axis=3) / np.maximum(w, 1e-9)
    e = base + offset[..., None] * n[:, :, None, :]  # (M, 4, T, 2) edge points
    wt = good.astype(np.float64)
    cnt = np.maximum(wt.sum(axis=2), 1.0)
    mu = (e * wt[..., None]).sum(axis=2) / cnt[..., None]  # (M, 4, 2)
    r = (e - mu[:, :, None, :]) * wt[..., None]
    cov = np.einsum("mktj,mktl->mkjl", r, r)  # (M, 4, 2, 2)
    _, vecs = np.linalg.eigh(cov)
    direction = vecs[..., :, 1]  # principal axis (largest eigenvalue)
    p1, d1 = mu[:, _PREV], direction[:, _PREV]  # edge i - 1 ends at corner i
    p2, d2 = mu, direction
    A = np.stack([d1, -d2], axis=-1)  # (M, 4, 2, 2)
    det = np.linalg.det(A)
    ok &= np.all(np.abs(det) > 1e-6, axis=1)
    A[np.abs(det) <= 1e-6] = np.eye(2)
    k = np.linalg.solve(A, (p2 - p1)[..., None])[..., 0]
    return p1 + k[..., :1] * d1, ok


def _sample_map(along: Array, across: Array) -> np.ndarray:
    """(R, S) float32 remap coordinates ``along + across`` [px] of (..., T, 1) points on the edges and
    (..., 1, S) offsets across them: summed in float64 and rounded once to float32 (``.astype``'s
    values), without the float64 array."""
    shape: tuple[int, ...] = np.broadcast_shapes(along.shape, across.shape)
    out = np.empty(shape, dtype=np.float32)
    np.add(along, across, out=out, casting="unsafe")
    return out.reshape(-1, shape[-1])


def _float_image(gray: np.ndarray) -> np.ndarray:
    """The (H, W) image as float32 (no copy when it already is)."""
    return np.asarray(gray, dtype=np.float32)


def refine_edge_lines(
    gray: np.ndarray, corners_px: Array, cells: int, gap_fraction: float | None = None
) -> tuple[Array, np.ndarray]:
    """First stage on (M, 4, 2) [px] corners; returns (corners (M, 4, 2) [px], refined (M,) bool).

    ``cells``: marker side in bits including the border (6x6 dictionary: 8);
    ``gap_fraction``: separation / marker length of the board (None if unknown).
    Markers whose edges are unclear, or whose fit does not settle (a pass moving a corner more than
    EDGE_MAX_SHIFT_PX is redone once from its own corners; the redo must move less), keep their input
    corners. All markers are done at once (one remap per pass; each marker's profiles as long as its
    own half-length, the rows padded to the longest); the result equals :func:`refine_marker` per marker.
    """
    c = np.asarray(corners_px, dtype=np.float64).reshape(-1, 4, 2)
    if len(c) == 0:
        return c.copy(), np.zeros(0, dtype=bool)
    side = np.mean(np.linalg.norm(c - c[:, _NEXT], axis=2), axis=1)  # (M,) [px]
    half = profile_half_all(side, cells, gap_fraction)
    lines, ok = _edge_lines(gray, c, half)
    far = ok & (_max_move(lines, c) > EDGE_MAX_SHIFT_PX)
    if far.any():
        again, ok_again = _edge_lines(gray, lines[far], half[far])
        ok[far] = ok_again & (_max_move(again, lines[far]) <= EDGE_MAX_SHIFT_PX)
        lines[far] = again
    return np.where(ok[:, None, None], lines, c), ok


def _edge_lines(img: np.ndarray, c: Array, half_px: Array) -> tuple[Array, np.ndarray]:
    """One pass of :func:`refine_marker` on (M, 4, 2) [px] quads with (M,) profile half-lengths [px] at once:
    (corners (M, 4, 2), ok (M,)); unclear markers keep ``c``. The move from ``c`` is the caller's check."""
    m = len(c)
    s, n_s = profile_offsets(half_px)  # (M, S), (M,)
    t = _EDGE_T  # (P,)
    a, b = c, c[:, _NEXT]  # edge i runs from corner i to corner i + 1
    length = np.linalg.norm(b - a, axis=2)  # (M, 4)
    good_len = np.all(length > 1e-9, axis=1)
    d = (b - a) / np.maximum(length, 1e-9)[..., None]
    n = d[..., ::-1] * _LEFT  # (M, 4, 2): (-d_y, d_x)
    centre = c.mean(axis=1, keepdims=True)
    flip = np.sum(n * (0.5 * (a + b) - centre), axis=2) < 0
    n[flip] *= -1.0  # outward: dark marker border inside, white outside
    p0 = a[:, :, None, :] + t[None, None, :, None] * (b - a)[:, :, None, :]  # (M, 4, P, 2)
    ss = s[:, None, None, :]  # (M, 1, 1, S)
    map_x = _sample_map(p0[..., 0, None], ss * n[:, :, None, None, 0])
    map_y = _sample_map(p0[..., 1, None], ss * n[:, :, None, None, 1])
    prof = remap_rows(img, map_x, map_y)  # (M * 4 * P, S) float32
    off = mid_crossings_all(prof, s, n_s, 4 * N_PROFILES).reshape(m, 4, N_PROFILES)
    valid = np.isfinite(off)  # (M, 4, P), NaN where unclear
    ok = good_len & np.all(valid.sum(axis=2) >= N_PROFILES // 2, axis=1)
    e = p0 + np.where(valid, off, 0.0)[..., None] * n[:, :, None, :]  # (M, 4, P, 2) edge points
    w = valid.astype(np.float64)
    cnt = np.maximum(w.sum(axis=2), 1.0)
    mu = (e * w[..., None]).sum(axis=2) / cnt[..., None]  # (M, 4, 2)
    r = (e - mu[:, :, None, :]) * w[..., None]
    _, vecs = np.linalg.eigh(np.einsum("mkpj,mkpl->mkjl", r, r))
    normal = vecs[..., :, 0]  # total least squares: the normal is the least-scatter axis
    rhs = np.sum(normal * mu, axis=2)  # (M, 4): line n . p = c
    A = np.stack([normal[:, _PREV], normal], axis=2)  # corner i joins edge i - 1 and edge i
    B = np.stack([rhs[:, _PREV], rhs], axis=2)
    det = np.linalg.det(A)
    singular = np.abs(det) < 1e-12
    ok &= ~np.any(singular, axis=1)
    A[singular] = np.eye(2)
    corners = np.linalg.solve(A, B[..., None])[..., 0]
    return np.where(ok[:, None, None], corners, c), ok
