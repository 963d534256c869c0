"""handeye.model_candidates: the candidates the forced options allow, and the choice among their scores."""

import numpy as np

from exocal.handeye import model_candidates as mc
from exocal.handeye.model_candidates import Candidate, CandidateScore


def _score(c: Candidate, h: float) -> CandidateScore:
    return CandidateScore(c, h, h, np.zeros(3))


def test_choose_prefers_the_simplest_model_within_the_tolerance():
    rigid = Candidate(False, "k1k2", False)
    rich = Candidate(True, "full", True)
    assert mc.choose([_score(rigid, 1.01), _score(rich, 1.0)]) == rigid  # 1 % worse, far simpler
    assert mc.choose([_score(rigid, 1.10), _score(rich, 1.0)]) == rich
    assert mc.choose([_score(rigid, float("inf")), _score(rich, 2.0)]) == rich


def test_candidates_follow_the_forced_options():
    base, fks = mc.candidates(True, None, None, None, None)
    assert {c.intrinsics for c in base} == {mc.GIVEN, "k1k2", "full"} and set(fks) == {False, True}
    base, fks = mc.candidates(True, True, None, False, False)
    assert base == [Candidate(False, mc.GIVEN, False)] and fks == [False]
    base, _ = mc.candidates(False, None, "k1", None, True)
    assert base == [Candidate(False, "k1", True)]
