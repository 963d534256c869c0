"""Outlier frames on a robust scale, whole-capture pairing shifts, and unusable solves.

A frame is an outlier when its chain RMS is above ``median + OUTLIER_MADS x s`` where
``s = 1.4826 x MAD`` of the per-frame chain RMS under the chosen model (and above
``OUTLIER_MEDIAN_FACTOR x median`` and ``OUTLIER_MIN_PX``), so no frame below the
median is ever rejected and the verdict does not hinge on one solve's details.

The rule is for gross errors (an image paired with the wrong robot pose, a bumped camera:
tens of pixels). Real robots' FK errors leave a tight core of per-frame RMS and stragglers at
2-4x the median (the ABB capture, bench/bench_realdata.py); with a 2x floor those stragglers were
rejected in some 4-fold training sets and kept in others, so the floor is the pre-fit's 4x.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from exocal.errors import SolveError
from exocal.geometry.se3 import Array
from exocal.handeye.chain import MAX_ITERATIONS, Unknowns, refine
from exocal.handeye.observations import chain_data, frames_rms
from exocal.vision.detect import BoardObservation

OUTLIER_MADS = 5.0
#: The pre-fit before the model is chosen (given or initial intrinsics, robust loss) excludes only gross
#: outliers (mis-paired images), at this multiple of the median; the verdict is the chosen model's.
PREFIT_MEDIAN_FACTOR = 4.0
#: The chosen model's verdict uses the same floor (2x rejected real frames in some folds, not others).
OUTLIER_MEDIAN_FACTOR = PREFIT_MEDIAN_FACTOR
OUTLIER_MIN_PX = 1.0
#: A solve is unusable when its RMS exceeds this many times the median per-frame PnP RMS (what the
#: detections allow) and UNUSABLE_MIN_PX, or its camera pose 1-sigma exceeds these.
UNUSABLE_RMS_FACTOR = 20.0
UNUSABLE_MIN_PX = 5.0
UNUSABLE_SIGMA_MM = 100.0
UNUSABLE_SIGMA_DEG = 5.0
#: Whole-capture shifts tried when the fit is bad; one is reported when it fits this much better.
PAIRING_SHIFTS = (1, -1, 2, -2)
PAIRING_GAIN = 5.0


#: Fewer consistent frames than this: the capture cannot be solved.
MIN_CONSISTENT_POSES = 3


class UnusableSolveError(SolveError):
    """The solve converged to something no one should use (RMS far above the detections, huge sigma)."""


class PairingShiftError(SolveError):
    """Every image fits the robot pose ``shift`` frames later (earlier when negative) far better."""


#: The likely cause an outlier's reason names by default.
WRONG_POSE = "image paired with the wrong robot pose?"


@dataclass(frozen=True)
class OutlierRule:
    median_px: float
    scale_px: float  # 1.4826 x MAD of the per-frame RMS
    threshold_px: float

    def reason(self, rms_px: float, cause: str = WRONG_POSE) -> str:
        """The reject reason of a frame at ``rms_px``; ``cause``: the likely cause to name
        (:func:`likely_cause`)."""
        return (
            f"outlier: chain residual {rms_px:.2f} px > {self.threshold_px:.2f} px (median {self.median_px:.2f} px "
            f"+ {OUTLIER_MADS:.0f} x robust scale {self.scale_px:.2f} px; {cause})"
        )


#: ... and when the chosen model held the given intrinsics fixed and they have no lens distortion: a frame
#: the missing distortion bends (the board near the image border, or far away where a few pixels of
#: model error grow into an outlier's residual) is then as likely as a mis-paired one.
FIXED_NO_DISTORTION = (
    "image paired with the wrong robot pose, or bent by the lens distortion the intrinsics lack "
    "(held fixed, with none)?"
)


def likely_cause(fixed_without_distortion: bool) -> str:
    """The cause a reject reason names (:data:`WRONG_POSE` or :data:`FIXED_NO_DISTORTION`)."""
    return FIXED_NO_DISTORTION if fixed_without_distortion else WRONG_POSE


def prefit_reason(rms_px: float, rule: OutlierRule, min_poses: int) -> str:
    """The reason of a frame the pre-fit rejected and the chosen model would keep: its verdict stands because the
    chosen model's check would have left fewer than ``min_poses`` frames (so the pre-fit's frames were kept)."""
    return (
        f"outlier of the pre-fit (chain residual now {rms_px:.2f} px, within {rule.threshold_px:.2f} px under the "
        f"chosen model, whose check would leave fewer than {min_poses} frames: the pre-fit's frames were kept)"
    )


def outlier_rule(frame_rms_px: Array, median_factor: float | None = None) -> OutlierRule:
    """The robust threshold over (F,) per-frame chain RMS [px]."""
    median_factor = OUTLIER_MEDIAN_FACTOR if median_factor is None else median_factor
    r = np.asarray(frame_rms_px, dtype=np.float64)
    r = r[np.isfinite(r)]
    med = float(np.median(r))
    s = 1.4826 * float(np.median(np.abs(r - med)))
    thr = max(med + OUTLIER_MADS * s, median_factor * med, OUTLIER_MIN_PX)
    return OutlierRule(med, s, thr)


def _rms_limit_px(pnp_rms_px: Sequence[float]) -> tuple[float, float]:
    """(median per-frame PnP RMS [px], the chain RMS [px] above which a solve is unusable)."""
    floor = float(np.median(pnp_rms_px)) if len(pnp_rms_px) else 0.0
    return floor, max(UNUSABLE_RMS_FACTOR * floor, UNUSABLE_MIN_PX)


def unusable_reason(
    rms_px: float, pnp_rms_px: Sequence[float], sigma_pos_mm: float, sigma_rot_deg: float
) -> str | None:
    """Why a solve is unusable, or None."""
    floor, limit = _rms_limit_px(pnp_rms_px)
    if not np.isfinite(rms_px) or rms_px > limit:
        return (
            f"the solve is unusable: RMS {rms_px:.1f} px, while each frame alone fits its board to {floor:.2f} px "
            f"(median PnP RMS; limit {limit:.1f} px): the robot poses do not explain the images"
        )
    if sigma_pos_mm > UNUSABLE_SIGMA_MM or sigma_rot_deg > UNUSABLE_SIGMA_DEG:
        return (
            f"the solve is unusable: camera pose 1-sigma {sigma_pos_mm:.0f} mm / {sigma_rot_deg:.1f} deg "
            f"(limit {UNUSABLE_SIGMA_MM:.0f} mm / {UNUSABLE_SIGMA_DEG:.0f} deg): the poses do not constrain it"
        )
    return None


#: A usable solve whose RMS is over this many times the median per-frame PnP RMS (and over POOR_FIT_MIN_PX) is
#: warned about: the model does not explain the images (real captures: 1.5-2x with FK errors of ~1 mm; a K with
#: fx 10 % off and fixed: 16x). Its own verify gate (from its residuals) is then as wide, so a gate cannot say it.
POOR_FIT_FACTOR = 5.0
POOR_FIT_MIN_PX = 1.0
#: How the warning begins (verify finds it among a calibration's warnings by it).
POOR_FIT = "poor fit"


def poor_fit_warning(rms_px: float, pnp_rms_px: Sequence[float], intrinsics_fixed: bool) -> str | None:
    """A warning for a solve that fits its frames far worse than each frame alone fits its board, or None."""
    floor, _ = _rms_limit_px(pnp_rms_px)
    if not (rms_px > POOR_FIT_FACTOR * floor and rms_px > POOR_FIT_MIN_PX):
        return None
    cause = (
        "the given K was kept fixed, and a wrong K fits like this: let the solve refine it"
        if intrinsics_fixed
        else "check the robot poses' pairing and units, the board spec and the robot model"
    )
    return (
        f"{POOR_FIT}: RMS {rms_px:.2f} px, {rms_px / max(floor, 1e-9):.0f}x what each frame alone allows (median PnP "
        f"RMS {floor:.2f} px): {cause}; its verify gate, from these residuals, is as wide"
    )


#: A pre-fit (rigid chain, fx..k2 and the scale free) this many times above the unusable limit ends the
#: solve before the model selection: the other candidates (per-pose FK errors, full distortion) move the
#: chain RMS by tens of percent, not by this factor.
HOPELESS_FACTOR = 4.0


def hopeless_reason(prefit_rms_px: float, pnp_rms_px: Sequence[float]) -> str | None:
    """The unusable message of a pre-fit HOPELESS_FACTOR x above the unusable RMS limit, or None."""
    _, limit = _rms_limit_px(pnp_rms_px)
    if np.isfinite(prefit_rms_px) and prefit_rms_px <= HOPELESS_FACTOR * limit:
        return None
    reason = unusable_reason(prefit_rms_px, pnp_rms_px, 0.0, 0.0)
    return None if reason is None else reason + f" (already in the pre-fit, {HOPELESS_FACTOR:g}x over the limit)"


def pairing_shift(n_frames: int, fit_rms: Callable[[list[tuple[int, int]]], float], bad_rms_px: float) -> int | None:
    """A whole-capture shift s for which pairing image i with robot pose i + s fits PAIRING_GAIN x better.

    ``fit_rms(pairs)`` solves with (image frame, robot frame) pairs and returns the chain RMS [px]
    (inf when the solve fails).
    """
    best: tuple[float, int] | None = None
    for s in PAIRING_SHIFTS:
        pairs = [(i, i + s) for i in range(n_frames) if 0 <= i + s < n_frames]
        if len(pairs) < 3:
            continue
        rms = fit_rms(pairs)
        if np.isfinite(rms) and (best is None or rms < best[0]):
            best = (rms, s)
    if best is not None and best[0] * PAIRING_GAIN < bad_rms_px:
        return best[1]
    return None


def shift_message(shift: int, rms_px: float) -> str:
    side = "later" if shift > 0 else "earlier"
    return (
        f"images look paired with the robot pose {abs(shift)} {side} (RMS {rms_px:.1f} px as recorded): "
        "every image matches the joint state recorded "
        f"{abs(shift)} frame(s) {side}; fix the pairing in capture.json (a buffered camera delivers old images)"
    )


def fit_excluding_outliers(
    obs: dict[int, BoardObservation],
    B: dict[int, Array],
    candidates: list[int],
    u: Unknowns,
    free_scale: bool,
    reject: bool,
    max_iterations: int = MAX_ITERATIONS,
    free_intrinsics: tuple[int, ...] = (),
) -> tuple[Unknowns, list[int], dict[int, float]]:
    """Robust (Cauchy) solves with the frames above the outlier threshold excluded, until stable.

    ``free_intrinsics`` (indices into ``[fx, fy, cx, cy, k1, k2, p1, p2, k3]``) are refined with the poses, so
    that a given K without distortion does not make the frames near the image border look like outliers."""
    used = list(candidates)
    rejected: dict[int, float] = {}
    for _ in range(4):
        data = chain_data([obs[i] for i in used], [B[i] for i in used])
        u = refine(
            data, u, free_intrinsics, free_scale, loss="cauchy", f_scale_px=1.0, max_iterations=max_iterations
        ).unknowns
        if not reject:
            break
        rms_all = dict(
            zip(
                candidates,
                frames_rms(u, [obs[i] for i in candidates], [B[i] for i in candidates]).tolist(),
                strict=True,
            )
        )
        thr = outlier_rule(np.array([rms_all[i] for i in used]), PREFIT_MEDIAN_FACTOR).threshold_px
        new_out = {i: r for i, r in rms_all.items() if r > thr}
        if set(new_out) == set(rejected):
            break
        rejected = new_out
        used = [i for i in candidates if i not in rejected]
        if len(used) < MIN_CONSISTENT_POSES:
            raise SolveError(
                f"too few consistent poses: {len(rejected)} of {len(candidates)} frames disagree with the robot "
                "poses; check that each image is paired with the joint state measured at that moment"
            )
    return u, used, rejected
