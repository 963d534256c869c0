"""Per-frame observations for the chain solve: stacking, per-frame residuals, initial intrinsics, PnP."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from exocal.errors import SolveError
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, Unknowns
from exocal.vision import intrinsics, pnp
from exocal.vision.detect import BoardObservation

#: Frames used for the closed-form initial guess and the initial intrinsics (evenly spread).
MAX_INIT_FRAMES = 40
#: A marker is dropped when a corner is this many times the median PnP corner residual away from
#: its own frame's PnP (and more than MARKER_OUTLIER_MIN_PX): a detection glitch, not robot error.
MARKER_OUTLIER_FACTOR = 8.0
MARKER_OUTLIER_MIN_PX = 0.2
MIN_MARKERS_KEPT = 2


def chain_data(obs: Sequence[BoardObservation], B: Sequence[Array]) -> ChainData:
    return ChainData(
        object_points_m=np.concatenate([o.object_points_m for o in obs]),
        image_points_px=np.concatenate([o.image_points_px for o in obs]),
        frame_index=np.concatenate([np.full(o.n_corners, k) for k, o in enumerate(obs)]),
        B=np.stack(B),
    )


def frame_rms(u: Unknowns, obs: BoardObservation, B: Array) -> float:
    """Chain RMS [px] of one frame under a solution."""
    return float(frames_rms(u, [obs], [B])[0])


def frames_rms(u: Unknowns, obs: Sequence[BoardObservation], B: Sequence[Array]) -> Array:
    """(F,) chain RMS [px] of each frame under a solution (one vectorised evaluation)."""
    data = chain_data(obs, B)
    m = ChainModel(data, u, (), False)
    sq = np.sum(m.residuals(m.x0()).reshape(-1, 2) ** 2, axis=1)
    n = np.bincount(data.frame_index, minlength=len(obs))
    return np.sqrt(np.bincount(data.frame_index, sq, len(obs)) / np.maximum(n, 1))


def spread(indices: Sequence[int], k: int = MAX_INIT_FRAMES) -> list[int]:
    """At most ``k`` of ``indices``, evenly spread."""
    if len(indices) <= k:
        return list(indices)
    return [indices[round(j)] for j in np.linspace(0, len(indices) - 1, k)]


def initial_intrinsics(
    obs: dict[int, BoardObservation],
    candidates: list[int],
    image_size: tuple[int, int],
    K_hint: Array | None,
    dist_hint: Array | None,
    fix_intrinsics: bool | None,
    dist_model: str | None,
) -> tuple[Array, Array, float | None]:
    """(K, dist, calibration RMS or None): the given K, else calibrateCamera over spread frames."""
    if K_hint is not None:
        dist = np.zeros(5) if dist_hint is None else np.asarray(dist_hint, dtype=np.float64)
        return np.asarray(K_hint, dtype=np.float64), dist, None
    if fix_intrinsics:
        raise SolveError("`fix_intrinsics` needs K: capture.json camera.K (or an intrinsics file)")
    views = spread(candidates)
    fit = intrinsics.calibrate(
        [obs[i].object_points_m for i in views],
        [obs[i].image_points_px for i in views],
        image_size,
        dist_model or "full",
        None,
    )
    return fit.K, fit.dist, fit.rms_px


def pnp_and_glitches(
    obs: dict[int, BoardObservation],
    candidates: list[int],
    K: Array,
    dist: Array,
) -> tuple[dict[int, Array], dict[int, float], int]:
    """(per-frame PnP pose, PnP RMS [px], markers dropped): markers whose corners disagree with their own
    frame's PnP are dropped from ``obs`` (in place)."""
    pnp_res = {
        i: pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, K, dist, covariance=False) for i in candidates
    }
    norms = np.concatenate([np.linalg.norm(r.residuals_px, axis=1) for r in pnp_res.values()])
    thr = max(MARKER_OUTLIER_FACTOR * float(np.median(norms)), MARKER_OUTLIER_MIN_PX)
    n_dropped = 0
    T_pnp: dict[int, Array] = {}
    rms: dict[int, float] = {}
    for i in candidates:
        r = pnp_res[i]
        o = obs[i]
        bad = np.linalg.norm(r.residuals_px, axis=1).reshape(-1, o.points_per_id).max(axis=1) > thr
        if bad.any() and (~bad).sum() * o.points_per_id >= 4 * MIN_MARKERS_KEPT:
            obs[i] = o.subset(~bad)
            n_dropped += int(bad.sum())
            r = pnp.solve_pnp(obs[i].object_points_m, obs[i].image_points_px, K, dist, covariance=False)
        T_pnp[i] = r.T_board_in_cam
        rms[i] = r.rms_px
    return T_pnp, rms, n_dropped
