"""Marker size vs square pitch: a marker printed at another size than its pitch says.

The print scale (:mod:`exocal.handeye.chain`) scales the whole board. A print whose
markers shrank or grew about their own centres (a 28 mm marker printed at 27.3 mm
on an unchanged 34 mm pitch) is a different error: each frame's own PnP sees it, as
the ratio of the marker size to the marker spacing is visible in one image. The ratio
``r`` (printed marker size / spec marker size, relative to the pitch) is estimated by
Gauss-Newton on the pooled per-frame PnP residuals with ``X(r) = c + r (X - c)`` for
each marker's corners ``X`` around its centre ``c``; its 1-sigma from the curvature.
Only marker corners (4 per id) of grid boards carry the ratio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exocal.geometry.se3 import Array
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation
from exocal.vision.observation import median_marker_px

#: Step of the numerical derivative, and the Gauss-Newton iterations.
STEP = 1e-3
ITERATIONS = 3
#: Solve with the ratio when it is off by more than this and by more than MIN_SIGMAS sigma. Warn of a misprint only
#: when it is also off by more than an edge bias of the corner detector of EDGE_BIAS_PX on each side of a marker
#: explains at the markers' size in the images (:func:`limit`): blur moves detected marker edges by up to ~0.08 px
#: (docs/benchmarks.md), which at 22 px markers (a half-resolution simulated capture) read as markers 0.5 % small on a
#: perfect board. Solving with that ratio still helps there (it takes up the bias: camera 0.032 mm with it, 0.059 mm
#: without), so it is applied; only the advice to fix the board file is withheld.
MIN_OFF = 0.005
MIN_SIGMAS = 5.0
EDGE_BIAS_PX = 0.1


@dataclass(frozen=True)
class MarkerScale:
    ratio: float  # printed marker size / spec marker size, at the printed pitch
    sigma: float
    significant: bool  # the solve uses the ratio
    misprint: bool = False  # and it is larger than the detector's edge bias explains: warn of the print


def rescale_markers(object_points_m: Array, ratio: float) -> Array:
    """(4M, 3) marker corners scaled by ``ratio`` about each marker's centre."""
    X = np.asarray(object_points_m, dtype=np.float64).reshape(-1, 4, 3)
    c = X.mean(axis=1, keepdims=True)
    return (c + ratio * (X - c)).reshape(-1, 3)


def printed_points(object_points_m: Array, board_kind: str, marker_scale: float | None, board_scale: float) -> Array:
    """(N, 3) [m] spec board points as printed: the measured marker size (``marker_scale``, applied to the
    marker corners of a grid board, four per marker), then the print scale ``board_scale``."""
    X = np.asarray(object_points_m, dtype=np.float64)
    if marker_scale is not None and board_kind == "grid" and len(X) % 4 == 0:
        X = rescale_markers(X, marker_scale)
    return board_scale * X


def applies(obs: Sequence[BoardObservation]) -> bool:
    """Marker corners of a grid board with a gap between markers (else marker size and pitch are one)."""
    o = obs[0]
    return o.points_per_id == 4 and o.board.kind == "grid" and bool(o.board.marker_separation_m)


def _residuals(obs: Sequence[BoardObservation], K: Array, dist: Array, ratio: float) -> Array:
    out = []
    for o in obs:
        X = rescale_markers(o.object_points_m, ratio)
        out.append(pnp.solve_pnp(X, o.image_points_px, K, dist, covariance=False).residuals_px.reshape(-1))
    return np.concatenate(out)


def estimate(obs: Sequence[BoardObservation], K: Array, dist: Array) -> MarkerScale | None:
    """The marker-size ratio from per-frame PnP, or None where it does not apply."""
    if not obs or not applies(obs):
        return None
    r = 1.0
    J = np.zeros(1)
    res = _residuals(obs, K, dist, r)
    for _ in range(ITERATIONS):
        J = (_residuals(obs, K, dist, r + STEP) - res) / STEP
        jj = float(J @ J)
        if jj <= 0:
            return None
        r -= float(J @ res) / jj
        res = _residuals(obs, K, dist, r)
    dof = max(len(res) - 6 * len(obs) - 1, 1)
    s2 = float(res @ res) / dof
    sigma = float(np.sqrt(s2 / max(float(J @ J), 1e-30)))
    off = abs(r - 1.0)
    significant = off > MIN_OFF and off > MIN_SIGMAS * sigma
    return MarkerScale(r, sigma, significant, significant and off > limit(marker_size_px(obs)))


def marker_size_px(obs: Sequence[BoardObservation]) -> float:
    """The median edge length [px] of the observed markers (4 corners each)."""
    return median_marker_px(np.concatenate([o.image_points_px for o in obs])) or 0.0


def limit(marker_px: float) -> float:
    """The smallest ratio offset called a misprint at markers ``marker_px`` [px] across: MIN_OFF, or what an edge
    bias of EDGE_BIAS_PX on both sides of a marker makes of its size, whichever is larger."""
    return max(MIN_OFF, 2.0 * EDGE_BIAS_PX / max(marker_px, 1e-9))


def warning(ms: MarkerScale, marker_length_m: float, separation_m: float, board_scale: float) -> str:
    printed = ms.ratio * marker_length_m * board_scale * 1000.0
    pitch = (marker_length_m + separation_m) * board_scale * 1000.0
    return (
        f"the markers measure {printed:.2f} mm (+/- {ms.sigma * marker_length_m * 1000.0:.2f} mm) on a "
        f"{pitch:.2f} mm pitch, the board file says {marker_length_m * 1000:.2f} mm markers on a "
        f"{(marker_length_m + separation_m) * 1000:.2f} mm pitch: the print's marker size does not match its "
        "pitch; measure a marker and the pitch with calipers and fix the board file (solved with the measured sizes)"
    )
