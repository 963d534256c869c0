"""What the model selection says to the user: the one-line summary, and the warning when the given K loses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from exocal.geometry.se3 import Array
from exocal.handeye import model_blend
from exocal.handeye.model_candidates import GIVEN, CandidateScore, Selection

#: The given K "loses clearly" when its best held-out RMS is this many times the chosen model's.
GIVEN_K_LOSES = 1.25


def px(v: float, other: float | None = None) -> str:
    """A held-out RMS for the summary: 2 decimals, 3 significant digits below 0.1 px (a simulator's 0.0332 px);
    with ``other`` (the value it is compared with), as many more digits (up to 5) as tell the two apart."""
    for digits in range(3, 6):
        text = f"{v:.{digits - 1}f}" if v >= 0.1 else f"{v:#.{digits}g}"
        if other is None or text != (f"{other:.{digits - 1}f}" if other >= 0.1 else f"{other:#.{digits}g}"):
            break
    return f"{text} px"


def _best(scores: Sequence[CandidateScore], given: bool) -> CandidateScore | None:
    pick = [s for s in scores if (s.candidate.intrinsics == GIVEN) == given and np.isfinite(s.heldout_rms_px)]
    return min(pick, key=lambda s: s.heldout_rms_px) if pick else None


def summary(
    sel: Selection, final_frames: Sequence[int] | None = None, scored_frames: Sequence[int] | None = None
) -> str:
    """One line: which model won and by how much ("refined the given K: held-out 2.1 px vs 8.4 px with it fixed").

    ``final_frames`` / ``scored_frames``: the frames the final fit uses and those the scores were made on; when
    the outlier check under the chosen model changed them, the line says so."""
    c = sel.chosen_score
    h = sel.heldout_rms_px
    # the rigid chain left out (FK errors random per pose): the choice, and so the comparison, is among the others
    pool = [s for s in sel.scores if s.candidate.fk_errors] if sel.rigid_left_out else sel.scores
    given, refined = _best(pool, True), _best(pool, False)
    if given is not None and refined is not None:
        if c.candidate.intrinsics == GIVEN:
            head = (
                f"kept the given K: held-out {px(h, refined.heldout_rms_px)} vs {px(refined.heldout_rms_px, h)} refined"
            )
        else:
            g = given.heldout_rms_px
            head = f"refined the given K: held-out {px(h, g)} vs {px(g, h)} with it fixed"
    else:
        others = [s for s in pool if s.candidate != c.candidate and np.isfinite(s.heldout_rms_px)]
        nxt = min(others, key=lambda s: s.heldout_rms_px) if others else None
        head = f"held-out {px(h)}"
        if nxt is not None:  # the chosen one may score a little worse: the simpler model within the tie tolerance
            what = "next best" if nxt.heldout_rms_px >= h else "for the best, within the tie tolerance"
            head = f"held-out {px(h, nxt.heldout_rms_px)} vs {px(nxt.heldout_rms_px, h)} {what}"
    scored = ""
    if final_frames is not None and scored_frames is not None and set(final_frames) != set(scored_frames):
        n_new = len(set(final_frames) - set(scored_frames))
        scored = f"; scored on {len(scored_frames)} frames, the final fit uses {len(final_frames)}" + (
            f" ({n_new} not scored)" if n_new and len(final_frames) == len(scored_frames) else ""
        )
    label = c.candidate.label
    if sel.blend is not None:
        single = min(s.heldout_rms_px for s in sel.scores if np.isfinite(s.heldout_rms_px))
        label = model_blend.label(sel.blend) + f"; best single model {px(single)}"
    why = ""
    if sel.rigid_left_out and (t := sel.fk_offset_test) is not None:
        why = (
            f"; robot FK errors random per pose (a common joint offset explains {t.explained:.0%} of them, F "
            f"{t.statistic:.2f}): the rigid chain and blends left out"
        )
    return f"{head} ({label}; {sel.n_folds}-fold, {len(sel.scores)} models tried{scored}{why})"


#: A refined focal length this far from the given one [relative] is named as the cause of a given K that loses.
FOCAL_OFF = 0.03


def given_K_warning(
    sel: Selection, has_dist: bool, K_given: Array | None = None, K_solved: Array | None = None
) -> str | None:
    """A warning when the given intrinsics predict held-out frames clearly worse than refined ones; the cause
    named is the focal length when the refined one (``K_solved`` (3, 3) [px]) is FOCAL_OFF from ``K_given``."""
    given, c, h = _best(sel.scores, True), sel.chosen_score, sel.heldout_rms_px
    if given is None or c.candidate.intrinsics == GIVEN or given.heldout_rms_px < GIVEN_K_LOSES * h:
        return None
    off = None
    if K_given is not None and K_solved is not None:
        f0, f1 = np.asarray(K_given)[[0, 1], [0, 1]], np.asarray(K_solved)[[0, 1], [0, 1]]
        rel = f1 / f0 - 1.0
        k = int(np.argmax(np.abs(rel)))
        off = (("fx", "fy")[k], float(f0[k]), float(f1[k]), float(rel[k])) if abs(rel[k]) > FOCAL_OFF else None
    if off is not None:
        cause = (
            f"the refined focal length {off[0]} is {off[2]:.0f} px against the given {off[1]:.0f} px ({off[3]:+.1%}): "
            "the given K looks like another camera, resolution or zoom setting"
        )
    elif not has_dist:
        cause = "the given K has no lens distortion (likely the cause: most lenses need k1, k2)"
    else:
        cause = "the given K may be from another resolution, focus or zoom setting"
    return (
        f"the given camera K predicts held-out frames at {px(given.heldout_rms_px)} vs {px(h)} "
        f"with K refined: {cause}; the solve refined it"
    )
