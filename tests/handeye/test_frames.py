"""frames: evenly spread held-out frames and the frames left to the fit."""

from __future__ import annotations

import itertools

import pytest

from exocal.errors import ExocalError
from exocal.handeye.frames import MIN_FIT_FRAMES, fit_frames, holdout_indices


def test_holdout_counts_and_fractions_are_spread_evenly() -> None:
    assert holdout_indices(12, 0) == []
    assert holdout_indices(12, 2) == [4, 7]
    assert holdout_indices(10, 0.2) == holdout_indices(10, 2)
    held = holdout_indices(20, 5)
    assert len(held) == 5 and 0 not in held and 19 not in held
    assert all(b - a >= 3 for a, b in itertools.pairwise(held))


def test_holdout_that_leaves_too_few_frames_names_the_parameter() -> None:
    with pytest.raises(ExocalError, match=r"`holdout` 11: expected 0..9 frames \(the fit needs >= 3 of 12\)"):
        holdout_indices(12, 11)
    with pytest.raises(ExocalError, match="`holdout` -1"):
        holdout_indices(12, -1)
    assert len(holdout_indices(12, 12 - MIN_FIT_FRAMES)) == 9


def test_fit_frames_drop_held_out_and_refuse_missing_frames() -> None:
    assert fit_frames(6, None, [2]) == [0, 1, 3, 4, 5]
    assert fit_frames(6, [5, 0, 2, 2], [2]) == [0, 5]
    with pytest.raises(ExocalError, match=r"`use_frames`: frames 7, 9 do not exist \(capture has frames 0..5\)"):
        fit_frames(6, [0, 9, 7], [])


def test_a_frame_whose_image_an_earlier_frame_has_is_a_duplicate():
    from exocal.handeye.frames import duplicate_frames

    assert duplicate_frames(["a", "b", "a", None, None, "b", "c", "a"]) == {2: 0, 5: 1, 7: 0}
    assert duplicate_frames([None, None]) == {}  # unread images are never called duplicates


def test_a_copy_is_fitted_once_and_never_verified_on_when_its_image_was_fitted():
    from exocal.handeye.frames import without_duplicates

    sha = ["a", "b", "c", "a", "b", "d", "d"]
    held, dropped = without_duplicates(sha, fit=[0, 1, 2, 4, 5], held=[3, 6])
    assert held == []  # 3 and 6 are copies of fitted frames: verifying on them would verify on the fit
    assert dropped == {3: (0, "held-out frames"), 4: (1, "fit"), 6: (5, "held-out frames")}
    assert without_duplicates(["a", "a"], fit=[0], held=[]) == ([], {})  # the copy excluded by the user: left so
    assert without_duplicates(["a", "a"], fit=[1], held=[]) == ([], {})  # the original excluded: the copy is fitted
    # the first frame with the image excluded: its copies are still fitted once and never verified on
    assert without_duplicates(["a", "a", "a", "b"], fit=[1, 2, 3], held=[]) == ([], {2: (1, "fit")})
    assert without_duplicates(["a", "a", "a", "b"], fit=[1, 3], held=[2]) == ([], {2: (1, "held-out frames")})
    assert without_duplicates([None, None, "a"], fit=[0, 1, 2], held=[]) == ([], {})  # unread: no copies
