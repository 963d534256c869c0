"""PASS / WARN / FAIL from numbers against the thresholds, and the banner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exocal.handeye.verify import DEFAULT_MAX_ERR_MM, DEFAULT_MAX_RMS_PX
from exocal.report import verdict as vd


@pytest.mark.parametrize(
    ("value", "level"),
    [(0.5, "PASS"), (1.0, "PASS"), (1.5, "WARN"), (2.0, "WARN"), (2.01, "FAIL"), (math.nan, "FAIL"), (None, "FAIL")],
)
def test_grade_boundaries(value: float | None, level: str) -> None:
    assert vd.grade(value, 1.0, 2.0) == level


def test_the_limits_are_the_ones_verify_uses() -> None:
    assert vd.MAX_RMS_PX == DEFAULT_MAX_RMS_PX and vd.MAX_ERR_MM == DEFAULT_MAX_ERR_MM


def test_solve_verdict() -> None:
    good = vd.solve_verdict(0.05, 20, 0)
    assert good.level == "PASS" and "RMS 0.050 px" in good.text and f"fail > {vd.MAX_RMS_PX:g} px" in good.text
    assert vd.solve_verdict(1.5, 20, 0).level == "WARN"
    assert vd.solve_verdict(2.5, 20, 0).level == "FAIL"
    rej = vd.solve_verdict(0.05, 18, 2)
    assert rej.level == "WARN" and "2 rejected" in rej.text
    warned = vd.solve_verdict(0.05, 20, 0, ["degenerate motion: the hand rotates only 10 deg"])
    assert warned.level == "WARN" and "degenerate motion" in warned.text
    assert vd.solve_verdict(0.05, 20, 0, sim_err=(0.01, 0.001)).level == "PASS"
    sim_bad = vd.solve_verdict(0.05, 20, 0, sim_err=(vd.SIM_GATE_MM + 0.5, 0.001))
    assert sim_bad.level == "FAIL" and "gate 1 mm" in sim_bad.text


def test_a_long_warning_is_cut_at_a_word_in_the_banner() -> None:
    long = "the markers measure 32.46 mm (+/- 0.01 mm) on a 35.91 mm pitch, the board file says 32.63 mm"
    line = vd.solve_verdict(0.05, 20, 0, [long]).lines[-1]
    assert line == "1 warning: the markers measure 32.46 mm (+/- 0.01 mm) on a 35.91 mm pitch..."  # not "... the bo"
    assert vd.clip("short", 70) == "short" and len(vd.clip(long, 40)) <= 40


def test_verify_verdict() -> None:
    assert vd.verify_verdict(True, 5, 0, 0.3, 0.5, 2.0, 3.0).level == "PASS"
    near = vd.verify_verdict(True, 5, 0, 1.9, 0.5, 2.0, 3.0)
    assert near.level == "WARN" and "limit 2" in near.text
    assert vd.verify_verdict(False, 5, 1, 2.5, 0.5, 2.0, 3.0).level == "FAIL"
    assert vd.verify_verdict(False, 0, 0, None, None, 2.0, 3.0).level == "FAIL"  # nothing verified
    # a calibration's own gate is not a round number: the banner gives it as the table does, with units
    own = vd.verify_verdict(True, 4, 0, 2.36, 1.24, 3.6447312, 9.7599068)
    assert "worst RMS 2.36 px (limit 3.64 px), 3D 1.24 mm (limit 9.76 mm)" in own.text


def test_detection_verdict() -> None:
    assert vd.detection_verdict(16, 16, 49.0, 0.02).level == "PASS"
    assert vd.detection_verdict(0, 16, None).level == "FAIL"
    assert vd.detection_verdict(12, 16, 49.0).level == "WARN"
    small = vd.detection_verdict(16, 16, 12.0)
    assert small.level == "WARN" and "warn < 20 px" in small.text
    assert vd.detection_verdict(16, 16, 49.0, 3.0).level == "FAIL"


def test_combine_and_worst() -> None:
    assert vd.worst([]) == "PASS" and vd.worst(["PASS", "FAIL", "WARN"]) == "FAIL"
    c = vd.combine([vd.Verdict("PASS", ("a",)), vd.Verdict("WARN", ("b",))])
    assert c.level == "WARN" and c.lines == ("a", "b")


def test_banner_adds_a_coloured_band_above() -> None:
    img = np.zeros((300, 400, 3), np.uint8)
    out = vd.with_banner(img, vd.Verdict("FAIL", ("one", "two")))
    assert out.shape[1] == 400 and out.shape[0] > 300
    assert np.array_equal(out[-300:], img)
    assert tuple(out[2, 2]) == vd.COLORS_BGR["FAIL"]
