"""PASS / WARN / FAIL of a picture from its numbers, and the banner that carries it.

The thresholds live here (or are imported here from where the solve and verify define them),
so a picture and the command that wrote it never disagree:

* reprojection RMS: FAIL above ``MAX_RMS_PX`` (verify's default per-frame limit), WARN above
  ``WARN_RMS_PX``; any solve warning (degenerate motion, print scale, rejected frames) is a WARN;
* held-out verify: FAIL when a frame fails its ``--max-rms-px`` / ``--max-err-mm``, WARN when the
  worst frame uses more than ``WARN_FRACTION`` of a limit;
* detection (render-test, pool overlays): FAIL without markers, WARN below ``SMALL_MARKER_PX`` or
  with markers missing;
* simulation: the camera pose error against the truth, FAIL above ``SIM_GATE_MM`` / ``SIM_GATE_DEG``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from exocal.handeye.verify import DEFAULT_MAX_ERR_MM, DEFAULT_MAX_RMS_PX
from exocal.report.canvas import filled

Level = Literal["PASS", "WARN", "FAIL"]
LEVELS: tuple[Level, ...] = ("PASS", "WARN", "FAIL")

MAX_RMS_PX = DEFAULT_MAX_RMS_PX  # [px] a frame above it fails verify; a solve above it is a FAIL
MAX_ERR_MM = DEFAULT_MAX_ERR_MM  # [mm] held-out 3D board position limit
WARN_RMS_PX = 1.0  # [px] a sharp, flat, well-lit board reprojects well below this
WARN_FRACTION = 0.75  # of a verify limit used by the worst frame
SMALL_MARKER_PX = 20.0  # [px] median marker edge below which 6x6 markers were seen to fail (at 720p)
SIM_GATE_MM = 1.0  # [mm] simulated camera pose error gate
SIM_GATE_DEG = 0.1  # [deg]

COLORS_BGR = {"PASS": (60, 170, 60), "WARN": (0, 170, 230), "FAIL": (50, 50, 220)}


@dataclass(frozen=True)
class Verdict:
    level: Level
    lines: tuple[str, ...]  # the numbers and the thresholds used, one short line each

    @property
    def text(self) -> str:
        return f"{self.level}: " + "; ".join(self.lines)


def worst(levels: Sequence[Level]) -> Level:
    return max(levels, key=LEVELS.index, default="PASS")


def grade(value: float | None, warn_above: float, fail_above: float) -> Level:
    """PASS up to ``warn_above``, WARN up to ``fail_above``, FAIL above it or when not finite / missing."""
    if value is None or not np.isfinite(value) or value > fail_above:
        return "FAIL"
    return "WARN" if value > warn_above else "PASS"


def clip(text: str, n: int) -> str:
    """``text`` cut to at most ``n`` characters at a word boundary, "..." marking the cut (the banner's line)."""
    if len(text) <= n:
        return text
    cut = text[: n - 3].rsplit(" ", 1)[0].rstrip(" ,;:(")
    return f"{cut}..."


def solve_verdict(
    rms_px: float,
    n_used: int,
    n_rejected: int,
    warnings: Sequence[str] = (),
    sim_err: tuple[float | None, float | None] = (None, None),
) -> Verdict:
    """A solve: RMS against the limits, warnings and rejections as WARN, the sim gate when truth is known."""
    levels = [grade(rms_px, WARN_RMS_PX, MAX_RMS_PX)]
    lines = [f"RMS {rms_px:.3f} px (warn > {WARN_RMS_PX:g}, fail > {MAX_RMS_PX:g} px)", f"{n_used} poses used"]
    if n_rejected:
        levels.append("WARN")
        lines[-1] += f", {n_rejected} rejected"
    if warnings:
        levels.append("WARN")
        lines.append(f"{len(warnings)} warning{'s' if len(warnings) > 1 else ''}: {clip(warnings[0], 70)}")
    pos, rot = sim_err
    if pos is not None and rot is not None:
        bad = pos > SIM_GATE_MM or rot > SIM_GATE_DEG
        levels.append("FAIL" if bad else "PASS")
        lines.append(f"sim camera error {pos:.3f} mm / {rot:.4f} deg (gate {SIM_GATE_MM:g} mm / {SIM_GATE_DEG:g} deg)")
    return Verdict(worst(levels), tuple(lines))


def verify_verdict(
    passed: bool,
    n_frames: int,
    n_failed: int,
    worst_rms_px: float | None,
    worst_err_mm: float | None,
    max_rms_px: float,
    max_err_mm: float,
) -> Verdict:
    """Held-out verification: FAIL when any frame failed, WARN when the worst frame is near a limit."""
    lines = [
        f"{n_frames} held-out frames, {n_failed} failed",
        f"worst RMS {_f(worst_rms_px, '.2f')} px (limit {max_rms_px:.2f} px), 3D {_f(worst_err_mm, '.2f')} mm "
        f"(limit {max_err_mm:.2f} mm)",
    ]
    if not passed or n_failed:
        return Verdict("FAIL", tuple(lines))
    near = any(
        v is not None and v > WARN_FRACTION * lim for v, lim in ((worst_rms_px, max_rms_px), (worst_err_mm, max_err_mm))
    )
    if near:
        lines.append(f"within {100 * (1 - WARN_FRACTION):.0f} % of a limit")
    return Verdict("WARN" if near else "PASS", tuple(lines))


def detection_verdict(
    n_markers: int, n_expected: int, marker_px: float | None, rms_px: float | None = None, what: str = "board"
) -> Verdict:
    """One board in one image: markers found of expected, their size, the PnP residual."""
    size = "-" if marker_px is None else f"{marker_px:.0f}"
    lines = [f"{what}: {n_markers}/{n_expected} markers, {size} px (warn < {SMALL_MARKER_PX:g} px)"]
    levels: list[Level] = ["PASS"]
    if n_markers == 0:
        levels.append("FAIL")
    elif n_markers < n_expected or (marker_px is not None and marker_px < SMALL_MARKER_PX):
        levels.append("WARN")
    if rms_px is not None:
        levels.append(grade(rms_px, WARN_RMS_PX, MAX_RMS_PX))
        lines.append(f"residual {rms_px:.2f} px (warn > {WARN_RMS_PX:g}, fail > {MAX_RMS_PX:g} px)")
    return Verdict(worst(levels), tuple(lines))


def combine(verdicts: Sequence[Verdict]) -> Verdict:
    return Verdict(worst([v.level for v in verdicts]), tuple(line for v in verdicts for line in v.lines))


def _f(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def with_banner(image_bgr: np.ndarray, verdict: Verdict) -> np.ndarray:
    """The image below a coloured band: the level in large letters, then the numbers and thresholds."""
    w = image_bgr.shape[1]
    scale = max(w / 1600.0, 0.45)
    line_h = int(42 * scale)
    band_h = int(20 * scale) + line_h * max(len(verdict.lines), 1) + int(10 * scale)
    band = filled(band_h, w, COLORS_BGR[verdict.level])
    big = 1.6 * scale
    th = max(2, round(3 * scale))
    (tw, _), _ = cv2.getTextSize(verdict.level, cv2.FONT_HERSHEY_DUPLEX, big, th)
    cv2.putText(band, verdict.level, (int(16 * scale), int(band_h / 2 + 22 * scale)), cv2.FONT_HERSHEY_DUPLEX, big,
                (255, 255, 255), th, cv2.LINE_AA)  # fmt: skip
    x = int(40 * scale) + tw
    for i, line in enumerate(verdict.lines):
        y = int(12 * scale) + line_h * (i + 1) - int(8 * scale)
        cv2.putText(band, line, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.8 * scale, (255, 255, 255),
                    max(1, round(2 * scale)), cv2.LINE_AA)  # fmt: skip
    img = image_bgr if image_bgr.ndim == 3 else cv2.cvtColor(image_bgr, cv2.COLOR_GRAY2BGR)
    return np.vstack([band, img])
