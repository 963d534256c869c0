"""handeye.model_report: the selection's one-line summary and the given-K warning."""

import numpy as np

from exocal.handeye import model_report
from exocal.handeye.model_candidates import GIVEN, Candidate, CandidateScore, Selection


def _selection(n_frames: int) -> Selection:
    given = Candidate(False, GIVEN, True)
    refined = Candidate(False, "k1k2", True)
    scores = [
        CandidateScore(given, 3.45, 3.0, np.full(n_frames, 3.45)),
        CandidateScore(refined, 1.39, 1.2, np.full(n_frames, 1.39)),
    ]
    return Selection(scores, refined, 4)


def test_summary_says_which_model_won_and_by_how_much():
    line = model_report.summary(_selection(16))
    assert line.startswith("refined the given K: held-out 1.39 px vs 3.45 px with it fixed (")
    assert line.endswith("; 4-fold, 2 models tried)")
    frames = list(range(16))
    assert model_report.summary(_selection(16), frames, frames[::-1]) == line  # same frames: nothing more to say


def test_summary_names_the_frames_scored_when_the_final_fit_uses_others():
    """The outlier check under the chosen model can reject (or keep) frames the scores were made with."""
    line = model_report.summary(_selection(12), list(range(14)), list(range(12)))
    assert line.endswith("; 4-fold, 2 models tried; scored on 12 frames, the final fit uses 14)")
    swapped = model_report.summary(_selection(12), [*range(11), 12], list(range(12)))  # one out, another in
    assert swapped.endswith("; scored on 12 frames, the final fit uses 12 (1 not scored))")


def test_given_K_warning_names_the_missing_distortion():
    msg = model_report.given_K_warning(_selection(16), has_dist=False)
    assert msg is not None and "3.45 px vs 1.39 px" in msg and "no lens distortion" in msg
    assert "another resolution" in (model_report.given_K_warning(_selection(16), has_dist=True) or "")


def test_given_K_warning_names_a_focal_length_off_before_the_distortion():
    K = np.array([[1487.0, 0, 790], [0, 1487.0, 600], [0, 0, 1]])
    K_solved = K.copy()
    K_solved[0, 0], K_solved[1, 1] = 1354.0, 1355.0  # the given K's fx is 10 % long
    msg = model_report.given_K_warning(_selection(16), False, K, K_solved)
    assert msg is not None and "the refined focal length fx is 1354 px against the given 1487 px (-8.9%)" in msg
    fy_only = K.copy()
    fy_only[1, 1] = 1060.0 / 1000.0 * 1487.0  # fy 6 % longer, fx as given: fy is named
    assert "focal length fy is 1576 px against the given 1487 px (+6.0%)" in (
        model_report.given_K_warning(_selection(16), False, K, fy_only) or ""
    )
    assert "no lens distortion" not in msg
    near = K.copy()
    near[0, 0] *= 1.01  # 1 %: not the cause; the missing distortion is named
    assert "no lens distortion" in (model_report.given_K_warning(_selection(16), False, K, near) or "")


def test_summary_keeps_three_digits_of_a_simulators_sub_tenth_pixel_scores():
    """A simulator's models all predict at ~0.03 px: two decimals would say "0.03 px vs 0.03 px"."""
    a, b = Candidate(False, "k1k2", False), Candidate(False, "full", False)
    sel = Selection(
        [CandidateScore(a, 0.03321, 0.03, np.full(8, 0.0332)), CandidateScore(b, 0.0341, 0.03, np.full(8, 0.0341))],
        a,
        4,
    )
    assert model_report.summary(sel).startswith("held-out 0.0332 px vs 0.0341 px next best (")
    assert model_report.px(1.394) == "1.39 px" and model_report.px(0.1) == "0.10 px"
    assert model_report.px(0.034) == "0.0340 px"  # trailing zeros kept


def test_summary_tells_near_ties_apart_and_says_when_the_simpler_model_scored_worse():
    """The sim's two best models score 0.033228 and 0.033212 px: the simpler one (scale fixed) is chosen."""
    fixed, free = Candidate(False, "k1k2", False), Candidate(False, "k1k2", True)
    scores = [
        CandidateScore(free, 0.033212, 0.03, np.full(8, 0.0332)),
        CandidateScore(fixed, 0.033228, 0.03, np.full(8, 0.0332)),
    ]
    line = model_report.summary(Selection(scores, fixed, 4))
    assert line.startswith("held-out 0.03323 px vs 0.03321 px for the best, within the tie tolerance (")
    assert model_report.px(2.001, 2.004) == "2.001 px" and model_report.px(2.0, 3.0) == "2.00 px"
