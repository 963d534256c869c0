"""Marker size vs pitch: a board whose markers were printed smaller than its pitch says (synthetic)."""

import numpy as np
import pytest
import synth

from exocal import boards
from exocal.geometry import se3
from exocal.handeye import marker_scale
from exocal.handeye import result as calibration
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

NOISE_PX = 0.15
RATIO = 27.3 / 28.0  # a 28 mm marker printed at 27.3 mm on its 34 mm pitch
RATIO_TOL = 0.002
POS_TOL_MM = 0.5


def _shrunk(ratio: float, seed: int = 51):
    rng = np.random.default_rng(seed)
    s = synth.make_scene(rng, 16)
    X = boards.geometry(s.board).all_corners
    Xp = marker_scale.rescale_markers(X, ratio)
    obs = [
        BoardObservation(
            s.board, np.array(s.board.ids), X, pnp.project(Xp, T, s.K, s.dist) + rng.normal(0, NOISE_PX, (len(X), 2))
        )
        for T in s.T_board_in_cam
    ]
    return s, obs


def test_rescale_keeps_marker_centres():
    X = np.arange(24, dtype=float).reshape(8, 3)
    Y = marker_scale.rescale_markers(X, 0.9)
    np.testing.assert_allclose(Y.reshape(2, 4, 3).mean(1), X.reshape(2, 4, 3).mean(1))
    np.testing.assert_allclose(marker_scale.rescale_markers(X, 1.0), X)


@pytest.mark.slow
def test_shrunk_markers_are_measured_and_named():
    s, obs = _shrunk(RATIO)
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions())
    assert out.marker_scale is not None and abs(out.marker_scale - RATIO) < RATIO_TOL
    msgs = [w for w in out.warnings if "the markers measure" in w]
    spec = s.board.marker_length_m * 1000
    assert msgs and f"{RATIO * spec:.1f}" in msgs[0][:40] and "pitch" in msgs[0]
    assert out.rms_px < 2 * NOISE_PX * np.sqrt(2)  # solved with the measured marker size
    assert se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0] < POS_TOL_MM
    cal = calibration.build_result(out, s.board, [f"{i}.png" for i in range(16)], synth.SIZE, None)
    assert cal.marker_scale == pytest.approx(out.marker_scale)
    pred = calibration.predict_pixels(cal, s.T_hand_in_world[0], obs[0].object_points_m)
    assert np.sqrt(np.mean(np.sum((pred - obs[0].image_points_px) ** 2, 1))) < 2 * NOISE_PX * np.sqrt(2)


@pytest.mark.slow
def test_exact_markers_give_no_warning():
    s, obs = _shrunk(1.0)
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions())
    assert out.marker_scale is None and not any("the markers measure" in w for w in out.warnings)


def test_printed_points_rescale_grid_markers_then_apply_the_print_scale() -> None:
    from exocal.handeye.marker_scale import printed_points, rescale_markers

    X = np.array([[0, 0, 0], [0.02, 0, 0], [0.02, 0.02, 0], [0, 0.02, 0]], dtype=np.float64)  # (4, 3) [m]
    np.testing.assert_array_equal(printed_points(X, "grid", 0.98, 1.01), 1.01 * rescale_markers(X, 0.98))
    np.testing.assert_array_equal(printed_points(X, "charuco", 0.98, 1.01), 1.01 * X)  # saddles: no marker size
    np.testing.assert_array_equal(printed_points(X, "grid", None, 1.0), X)
    np.testing.assert_array_equal(printed_points(X[:3], "grid", 0.98, 1.0), X[:3])  # not whole markers


def test_the_offset_taken_for_a_print_error_grows_as_markers_shrink_in_the_image() -> None:
    """A detector edge bias of EDGE_BIAS_PX a side is 2 * 0.1 / 22 = 0.9 % of a 22 px marker: a perfect board in a
    half-resolution simulated capture read 0.5 % small and was reported misprinted."""
    assert marker_scale.limit(22.0) == pytest.approx(2 * marker_scale.EDGE_BIAS_PX / 22.0)
    assert marker_scale.limit(22.0) > 0.0052  # the false report's 32.46 / 32.63 mm
    assert marker_scale.limit(80.0) == marker_scale.MIN_OFF  # large markers: the print tolerance
    assert marker_scale.limit(40.0) == marker_scale.MIN_OFF


@pytest.mark.slow
def test_a_small_offset_on_small_markers_is_not_called_a_misprint() -> None:
    """0.7 % small markers: called a misprint at these ~39 px markers, not when the same views make them ~20 px
    (a detector edge bias can do that there); both solves use the measured ratio."""
    _, obs = _shrunk(0.993)
    s, _ = _shrunk(1.0)
    big = marker_scale.estimate(obs, s.K, s.dist)
    assert big is not None and big.significant and abs(big.ratio - 0.993) < RATIO_TOL
    assert marker_scale.marker_size_px(obs) == pytest.approx(39.4, abs=0.5)
    half = [BoardObservation(o.board, o.ids, o.object_points_m, o.image_points_px / 2) for o in obs]
    K_half = np.diag([0.5, 0.5, 1.0]) @ s.K
    small = marker_scale.estimate(half, K_half, s.dist)
    assert small is not None and abs(small.ratio - big.ratio) < 1e-3
    assert big.misprint and small.significant and not small.misprint  # solved with, but not blamed on the print
