"""Capture mistakes the solve names: the camera moved mid-capture, the image / robot-pose pairing shifted."""

from __future__ import annotations

import numpy as np

from exocal.errors import SolveError
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye import outliers
from exocal.handeye.chain import Unknowns, refine
from exocal.handeye.observations import chain_data, frame_rms, frames_rms
from exocal.vision.detect import BoardObservation

MIN_POSES = 3


class CameraMovedError(SolveError):
    """The frames split into two groups that each fit a different camera pose."""


def check_pairing(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    candidates: list[int],
    T_pnp: dict[int, Array],
    intr: Array,
    force: bool,
    warnings: list[str],
) -> None:
    """Raise PairingShiftError (a warning when forced) when a whole-capture shift of the pairing fits far better."""
    pos = {i: k for k, i in enumerate(candidates)}

    def fit_rms(pairs: list[tuple[int, int]]) -> float:
        p = [(i, j) for i, j in pairs if i in pos and j in pos]
        if len(p) < MIN_POSES:
            return float("inf")
        o = [obs[i] for i, _ in p]
        b = [B[j] for _, j in p]
        try:
            est = handeye.best_closed_form(b, [T_pnp[i] for i, _ in p])
            u0 = Unknowns(est.T_cam_in_mount, est.T_board_in_mount, intr, 1.0)
            u1 = refine(chain_data(o, b), u0, (), False, loss="cauchy", f_scale_px=1.0).unknowns
        except SolveError:
            return float("inf")
        return float(np.median(frames_rms(u1, o, b)))

    bad_rms_px = fit_rms([(i, i) for i in candidates])
    shift = outliers.pairing_shift(
        len(candidates), lambda pr: fit_rms([(candidates[a], candidates[b]) for a, b in pr]), bad_rms_px
    )
    if shift is None:
        return
    msg = outliers.shift_message(shift, bad_rms_px)
    if not force:
        raise outliers.PairingShiftError(msg + "; nothing written (force solves the pairing as recorded)")
    warnings.append(msg)


def check_camera_moved(candidates: list[int], B: dict[int, Array], T_pnp: dict[int, Array]) -> None:
    """Raise CameraMovedError when a split k | k+1 gives two self-consistent groups but the whole is not."""
    n = len(candidates)
    if n < 2 * MIN_POSES:
        return

    def score(idx: list[int]) -> float:
        return handeye.chain_consistency_mm(
            handeye.best_closed_form([B[i] for i in idx], [T_pnp[i] for i in idx]),
            [B[i] for i in idx],
            [T_pnp[i] for i in idx],
        )

    whole = score(candidates)
    best: tuple[float, int, float, float] | None = None
    for k in range(MIN_POSES, n - MIN_POSES + 1):
        left, right = score(candidates[:k]), score(candidates[k:])
        if best is None or max(left, right) < best[0]:
            best = (max(left, right), k, left, right)
    if best is None:
        return
    worst_side, k, left, right = best
    if whole > 5.0 * max(worst_side, 0.2):
        a, b = candidates[k - 1], candidates[k]
        raise CameraMovedError(
            f"the camera appears to have moved between frame {a} and frame {b}: frames {candidates[0]}..{a} and "
            f"{b}..{candidates[-1]} each fit one camera pose (board position consistency {left:.1f} mm and "
            f"{right:.1f} mm) but together disagree by {whole:.1f} mm; recapture, or solve one group with "
            f"`use_frames` {candidates[0]}-{a} (or {b}-{candidates[-1]})",
            split_after=a,
        )


def run_pairing_shift(u: Unknowns, rms_px: float, obs: dict, B: dict, run: list[int]) -> int | None:
    """A shift s in {-1, +1} for which image i fits robot pose i+s much better."""
    for s in (-1, 1):
        rms = [frame_rms(u, obs[i], B[i + s]) for i in run if (i + s) in B]
        if rms and len(rms) >= len(run) - 1 and np.median(rms) < 3.0 * max(rms_px, 0.1):
            return s
    return None
