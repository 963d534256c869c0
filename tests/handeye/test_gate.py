"""gate: verify's default thresholds from the in-sample frames and the propagated 1-sigma, with the basis stated."""

import pytest

from exocal.handeye import gate

FX_PX = 1000.0
DISTANCE_M = 1.0


def test_gate_is_the_worst_frame_plus_the_propagated_sigma_and_says_so():
    v = gate.default_thresholds([0.4, 1.0, 0.7], [0.5, 2.0], 0.2, DISTANCE_M, FX_PX)
    assert v.max_rms_px == pytest.approx(gate.GATE_FACTOR * 1.0 + gate.GATE_SIGMAS * 0.2)
    sig_mm = 0.2 * DISTANCE_M * 1000.0 / FX_PX
    assert v.max_err_mm == pytest.approx(gate.GATE_FACTOR * 2.0 + gate.GATE_SIGMAS * sig_mm)
    assert v.reference_distance_m == DISTANCE_M
    assert v.basis.startswith("from the calibration: 2 x the worst in-sample frame (1.00 px / 2.00 mm)")
    assert "+ 3 x the propagated prediction 1-sigma (0.20 px / 0.20 mm)" in v.basis
    assert "at least" not in v.basis


def test_a_floored_gate_states_the_floor_it_used():
    """A sharp simulated capture: 2 x 0.06 px + 3 x 0 would be 0.12 px; the gate is the 0.5 px floor, and says it."""
    v = gate.default_thresholds([0.06], [0.05], 0.0, DISTANCE_M, FX_PX)
    assert (v.max_rms_px, v.max_err_mm) == (gate.GATE_MIN_PX, gate.GATE_MIN_MM)
    assert f", at least {gate.GATE_MIN_PX:g} px / {gate.GATE_MIN_MM:g} mm;" in v.basis
    v = gate.default_thresholds([0.06], [3.0], 0.0, DISTANCE_M, FX_PX)  # only the px limit floored
    assert v.max_err_mm == pytest.approx(6.0) and f", at least {gate.GATE_MIN_PX:g} px;" in v.basis
