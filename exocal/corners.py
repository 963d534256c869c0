"""Marker corners from straight-edge fits (more accurate than ``cornerSubPix``).

``cornerSubPix`` on the L-shaped corner of a marker is pulled ~0.2-0.3 px towards
the marker's inside even on ideal images (measured on supersampled synthetic
renders: median 0.24-0.30 px vs 0.04 px with edge fits). Here each marker edge
is located by the sub-pixel mid-level crossing of intensity profiles across it
(away from the corners), a line is fitted, and corners are the intersections of
neighbouring edge lines. With a symmetric blur the mid-level crossing of a
straight edge is the true edge. Profiles are kept shorter than the marker's
border cell and the gap to the next marker, so neighbours never enter them.

Measured corner errors (median / RMS / max, px) against the true projection:
MuJoCo renders of the example pose list at 1080p (markers 36-57 px): cornerSubPix
0.33 / 0.50 / 2.09, edge lines 0.044 / 0.073 / 0.52; homography-rendered boards
with 2 DN noise and 0.5 px blur: cornerSubPix 0.32 / 0.56 / 1.75, edge lines
0.034 / 0.055 / 0.17. (An area-under-profile variant was tried and was worse on
the MuJoCo renders.)
"""

from __future__ import annotations

import cv2
import numpy as np

from exocal.se3 import Array

#: Fraction of each edge (from both ends) skipped near the corners, where the L shape bends profiles.
CORNER_SKIP = 0.2
#: Profiles sampled per edge.
N_PROFILES = 21
PROFILE_STEP_PX = 0.05
MAX_HALF_PX = 3.0
#: Profile half-length as a fraction of the smaller of the border cell and the gap to a neighbour.
HALF_FRACTION = 0.8
MIN_HALF_PX = 1.0
MIN_CONTRAST_DN = 20.0


def _mid_crossings(profiles: Array, s: Array) -> Array:
    """Sub-pixel mid-level crossing (dark -> bright) of each row of (P, S) profiles; NaN where unclear."""
    q = max(profiles.shape[1] // 4, 1)
    lo = profiles[:, :q].mean(axis=1)
    hi = profiles[:, -q:].mean(axis=1)
    mid = 0.5 * (lo + hi)
    up = (profiles[:, :-1] < mid[:, None]) & (profiles[:, 1:] >= mid[:, None])
    out = np.full(len(profiles), np.nan)
    good = (hi - lo >= MIN_CONTRAST_DN) & (up.sum(axis=1) == 1)
    for r in np.flatnonzero(good):
        k = int(np.flatnonzero(up[r])[0])
        f = (mid[r] - profiles[r, k]) / (profiles[r, k + 1] - profiles[r, k])
        out[r] = s[k] + f * (s[k + 1] - s[k])
    return out


def _fit_line(points: Array) -> tuple[Array, float]:
    """Total-least-squares line ``n . p = c`` through (N, 2) points; n unit."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c)
    n = vt[1]
    return n, float(n @ c)


def refine_marker(gray: np.ndarray, corners_px: Array, half_px: float = MAX_HALF_PX) -> Array | None:
    """(4, 2) [px] corners (ArUco order) from edge-line intersections, or None when an edge is unclear."""
    img = gray.astype(np.float32)
    c = np.asarray(corners_px, dtype=np.float64).reshape(4, 2)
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
        off = _mid_crossings(prof.astype(np.float64), s)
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
    if np.max(np.linalg.norm(out - c, axis=1)) > 2.0:
        return None  # far from the detector's corners: something else was fitted
    return out


def profile_half_px(marker_px: float, cells: int, gap_fraction: float | None) -> float:
    """Profile half-length: inside the marker's border cell and the gap to a neighbour."""
    cell = marker_px / cells
    gap = marker_px * gap_fraction if gap_fraction else cell
    return float(np.clip(HALF_FRACTION * min(cell, gap), MIN_HALF_PX, MAX_HALF_PX))


def refine_corners(
    gray: np.ndarray, corners_px: Array, cells: int, gap_fraction: float | None = None
) -> tuple[Array, np.ndarray]:
    """Refine (M, 4, 2) [px] marker corners; returns (corners (M, 4, 2) [px], refined (M,) bool).

    ``cells``: marker side in bits including the border (6x6 dictionary: 8);
    ``gap_fraction``: separation / marker length of the board (None if unknown).
    Markers whose edges are unclear keep their input corners.
    """
    c = np.asarray(corners_px, dtype=np.float64).reshape(-1, 4, 2)
    out = c.copy()
    ok = np.zeros(len(c), dtype=bool)
    for m in range(len(c)):
        side = float(np.mean(np.linalg.norm(c[m] - np.roll(c[m], -1, axis=0), axis=1)))
        r = refine_marker(gray, c[m], profile_half_px(side, cells, gap_fraction))
        if r is not None:
            out[m], ok[m] = r, True
    return out, ok
