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
        raise outliers.PairingShiftError(msg + "; nothing written (`force` solves the pairing as recorded)")
    warnings.append(msg)


#: The whole capture must disagree by this factor more than the worse of two groups (and than
#: CAMERA_MOVED_FLOOR_MM) for the split to count as a moved camera.
CAMERA_MOVED_FACTOR = 5.0
CAMERA_MOVED_FLOOR_MM = 0.2


def check_camera_moved(candidates: list[int], B: dict[int, Array], T_pnp: dict[int, Array]) -> None:
    """Raise CameraMovedError when a split k | k+1 gives two self-consistent groups but the whole is not.

    A split counts when the worse of its two groups is below ``whole / CAMERA_MOVED_FACTOR`` (and the
    whole above ``CAMERA_MOVED_FACTOR x CAMERA_MOVED_FLOOR_MM``); the best split (lowest worse group) is
    named. Exact shortcuts, the verdict is the full search's: a consistent whole cannot trigger, and a
    split whose first group scored is already too inconsistent needs no fit of its second group.
    """
    n = len(candidates)
    if n < 2 * MIN_POSES:
        return
    cache: dict[tuple[int, int], float] = {}

    def score(a: int, b: int) -> float:  # closed-form consistency [mm] of candidates[a:b]
        if (a, b) not in cache:
            idx = candidates[a:b]
            Bs, Ts = [B[i] for i in idx], [T_pnp[i] for i in idx]
            cache[(a, b)] = handeye.chain_consistency_mm(handeye.best_closed_form(Bs, Ts), Bs, Ts)
        return cache[(a, b)]

    whole = score(0, n)
    limit = whole / CAMERA_MOVED_FACTOR  # a split triggers when both its groups score below this
    if whole <= CAMERA_MOVED_FACTOR * CAMERA_MOVED_FLOOR_MM:
        return
    splits = range(MIN_POSES, n - MIN_POSES + 1)
    # the smaller group first: its fit is cheaper, and a group above the limit rules its split out
    if not any(
        score(0, k) < limit and score(k, n) < limit if k <= n - k else score(k, n) < limit and score(0, k) < limit
        for k in splits
    ):
        return
    best: tuple[float, int, float, float] | None = None
    for k in splits:
        left, right = score(0, k), score(k, n)
        if best is None or max(left, right) < best[0]:
            best = (max(left, right), k, left, right)
    if best is None:
        return
    worst_side, k, left, right = best
    if whole > CAMERA_MOVED_FACTOR * max(worst_side, CAMERA_MOVED_FLOOR_MM):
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
