"""Held-out scores: the folds, and fold scores from a ForkPool adding up to the serial score bit for bit."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import synth

from exocal.estimation import fork_pool
from exocal.geometry.projection import intrinsics_vector
from exocal.handeye import closed_form as handeye
from exocal.handeye import heldout
from exocal.handeye import model_selection as ms
from exocal.handeye.chain import Unknowns
from exocal.handeye.model_candidates import Candidate
from exocal.handeye.observations import chain_data


def test_folds_interleave_the_frames():
    f = heldout.folds(10, 4)
    assert [list(x) for x in f] == [[0, 4, 8], [1, 5, 9], [2, 6], [3, 7]]


@pytest.fixture(scope="module")
def fitted():
    """A 16-pose scene's chain data and all-frames fit of the k1k2 / free-scale candidate."""
    rng = np.random.default_rng(31)
    s = synth.make_scene(rng, 16, dist=np.array([-0.12, 0.08, 0.0, 0.0, 0.0]))
    obs = [o for o in synth.observations(s, rng, 0.15) if o is not None]
    B = [handeye.chain_motion(T, s.mode) for T in s.T_hand_in_world]
    data = chain_data(obs, B)
    u0 = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    c = Candidate(False, "k1k2", True)
    return data, ms.fit(data, u0, c).refined.unknowns, c


def test_fold_scores_from_a_fork_pool_add_up_to_the_serial_score(fitted, monkeypatch):
    data, u, c = fitted
    serial = heldout.heldout(data, u, c)
    monkeypatch.setattr(fork_pool, "free_cores", lambda: 1)  # a free core, no other thread: the pool forks
    monkeypatch.setattr(fork_pool, "other_threads", lambda: 0)  # (earlier tests of the suite may leave idle ones)
    with fork_pool.ForkPool(functools.partial(heldout.fold_work, data, None)) as pool:
        tickets = [pool.submit((c, u, test)) for test in heldout.folds(data.n_frames)]
        assert pool.pid is not None
        forked = heldout.pooled(data.n_frames, heldout.FOLDS, (pool.result(t) for t in tickets))
    assert np.isfinite(serial[0]) and serial[0].hex() == forked[0].hex()
    assert serial[1].tobytes() == forked[1].tobytes()
