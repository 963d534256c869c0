"""Model selection by held-out prediction: folds, the selected model, and what the solve reports."""

import numpy as np
import pytest
import synth

from exocal.handeye import model_report
from exocal.handeye import model_selection as ms
from exocal.handeye.model_candidates import GIVEN, Candidate
from exocal.handeye.pipeline import SolveOptions, solve_chain

NOISE_PX = 0.15
DIST = np.array([-0.12, 0.08, 0.0, 0.0, 0.0])


def test_folds_interleave_the_frames():
    f = ms.folds(10, 4)
    assert [list(x) for x in f] == [[0, 4, 8], [1, 5, 9], [2, 6], [3, 7]]


@pytest.fixture(scope="module")
def distorted():
    rng = np.random.default_rng(31)
    s = synth.make_scene(rng, 16, dist=DIST)
    return s, synth.observations(s, rng, NOISE_PX)


@pytest.mark.slow
def test_a_given_K_without_distortion_is_refined_and_the_cause_named(distorted):
    s, obs = distorted
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(K_hint=s.K))
    assert out.model is not None and out.model.intrinsics != GIVEN and out.selection is not None
    given = [x for x in out.selection.scores if x.candidate.intrinsics == GIVEN]
    assert (
        given
        and min(x.heldout_rms_px for x in given)
        > model_report.GIVEN_K_LOSES * out.selection.chosen_score.heldout_rms_px
    )
    line = model_report.summary(out.selection)
    assert line.startswith("refined the given K: held-out") and "with it fixed" in line
    assert any("no lens distortion" in w for w in out.warnings)
    assert out.rms_px < 2 * NOISE_PX * np.sqrt(2)


def test_explicit_options_force_one_model_without_selection(distorted):
    s, obs = distorted
    opts = SolveOptions(K_hint=s.K, fix_intrinsics=True, model_fk_errors=False, assume_exact_board=True)
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, opts)
    assert out.selection is None and out.model == Candidate(False, GIVEN, False)
    assert not any("no lens distortion" in w for w in out.warnings)  # nothing compared, nothing claimed


@pytest.mark.slow
@pytest.mark.parametrize("scale", [1.0, 0.97])
def test_print_scale_warning_only_when_significant_under_the_chosen_model(scale):
    rng = np.random.default_rng(33)
    s = synth.make_scene(rng, 16, scale=scale)
    out = solve_chain(synth.observations(s, rng, NOISE_PX), s.T_hand_in_world, synth.SIZE, SolveOptions())
    printed = [w for w in out.warnings if "printed at" in w]
    if scale == 1.0:
        assert not printed
    else:
        assert out.model is not None and out.model.free_scale and printed and "97.0 %" in printed[0]
