"""The fold-rule experiment (bench/bench_foldrule.py): each rule partitions the frames, deterministically, and
the in-process rule swaps back exocal's own heldout()/folds()."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark lives in bench/, beside the package

from bench import bench_foldrule as bf  # noqa: E402
from exocal.geometry import se3  # noqa: E402
from exocal.handeye import heldout as ho  # noqa: E402
from exocal.handeye import model_selection as ms  # noqa: E402
from exocal.handeye.chain_model import ChainData  # noqa: E402


def _data(n: int, seed: int = 3) -> ChainData:
    rng = np.random.default_rng(seed)
    B = np.stack([se3.make_T(se3.rpy_to_R(rng.normal(0, 0.3, 3)), rng.uniform(-0.3, 0.3, 3)) for _ in range(n)])
    return ChainData(np.zeros((n, 3)), np.zeros((n, 2)), np.arange(n), B)


@pytest.mark.parametrize("name", list(bf.RULES))
@pytest.mark.parametrize("n", [8, 12, 13, 16])
def test_every_rule_holds_each_frame_out_exactly_once_in_folds_of_equal_size(name: str, n: int) -> None:
    folds = bf.RULES[name](_data(n), 4)
    assert len(folds) == 4
    assert sorted(np.concatenate(folds).tolist()) == list(range(n))
    assert max(map(len, folds)) - min(map(len, folds)) <= 1
    assert [f.tolist() for f in bf.RULES[name](_data(n), 4)] == [f.tolist() for f in folds]  # deterministic


def test_interleaved_is_exocals_rule() -> None:
    assert [f.tolist() for f in bf.interleaved(_data(10), 4)] == [f.tolist() for f in ms.folds(10, 4)]


def test_position_clusters_group_nearby_poses() -> None:
    # two tight groups of 4 poses 1 m apart: with 2 folds each fold is one group
    p = np.r_[np.zeros((4, 3)), np.ones((4, 3))] + np.random.default_rng(0).normal(0, 0.01, (8, 3))
    B = np.stack([se3.make_T(np.eye(3), x) for x in p[[0, 4, 1, 5, 2, 6, 3, 7]]])
    data = ChainData(np.zeros((8, 3)), np.zeros((8, 2)), np.arange(8), B)
    for rule in (bf.RULES["cluster_pos"], bf.RULES["pca_pos"]):
        assert sorted(f.tolist() for f in rule(data, 2)) == [[0, 2, 4, 6], [1, 3, 5, 7]]


def test_fold_rule_swaps_the_selection_back(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = []

    def fake_heldout(data, u_full, c, k=ms.FOLDS, motion_jacobians=None, fold_fits=None):  # type: ignore[no-untyped-def]
        seen.append([f.tolist() for f in ho.folds(data.n_frames, k)])  # the folds heldout() uses
        return 1.0, np.ones(data.n_frames)

    monkeypatch.setattr(ms, "heldout", fake_heldout)
    orig_folds, orig_select = ho.folds, ms.select
    with bf.fold_rule("contiguous"):
        ms.heldout(_data(8), None, None, 4)
        assert ms.heldout is not fake_heldout
        assert ms.select.keywords == {"parallel": False}  # type: ignore[attr-defined]  # the serial path
    assert ms.heldout is fake_heldout and ho.folds is orig_folds and ms.select is orig_select
    assert seen == [[[0, 1], [2, 3], [4, 5], [6, 7]]]
    with bf.fold_rule("w_interleaved"):
        pooled, _ = ms.heldout(_data(8), None, None, 4)
    assert pooled == pytest.approx(1.0)  # equal frame errors: any weighting gives the same pooled RMS


def test_a_w_rule_weights_each_frame_by_its_distance_to_the_nearest_training_pose(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Hand positions 0..7 m on a line, contiguous folds of two: the end frames are 2 m from their nearest training
    pose, the others 1 m (the median nearest-neighbour distance), so weights 2, 1, ..., 1, 2 (the test above gives
    every frame the same error, where any weighting returns the same pooled score)."""
    frame_rms = np.arange(1.0, 9.0)

    def fake_heldout(data, full, c, k=ms.FOLDS, motion_jacobians=None, fold_fits=None):  # type: ignore[no-untyped-def]
        return float(np.sqrt(np.mean(frame_rms**2))), frame_rms

    monkeypatch.setattr(ms, "heldout", fake_heldout)
    B = np.stack([se3.make_T(np.eye(3), [float(i), 0.0, 0.0]) for i in range(8)])
    data = ChainData(np.zeros((8, 3)), np.zeros((8, 2)), np.arange(8), B)
    w = np.array([2.0, 1, 1, 1, 1, 1, 1, 2])
    with bf.fold_rule("contiguous"):
        plain, _ = ms.heldout(data, None, None, 4)
    with bf.fold_rule("w_contiguous"):
        weighted, per_frame = ms.heldout(data, None, None, 4)
    assert plain == pytest.approx(np.sqrt(np.mean(frame_rms**2)))
    assert weighted == pytest.approx(np.sqrt(np.sum(w * frame_rms**2) / np.sum(w))) and weighted > plain
    assert per_frame is frame_rms  # the per-frame scores are the selection's own


def test_fold_rule_reaches_the_fold_fits() -> None:
    """Under a rule, a real selection's held-out frames are the rule's (the serial path's heldout() is used)."""
    import synth

    from exocal.handeye.pipeline import SolveOptions, solve_chain

    rng = np.random.default_rng(31)
    s = synth.make_scene(rng, 12)
    obs = synth.observations(s, rng, 0.15)
    calls: list[list[list[int]]] = []
    fold_score = ho.fold_score

    def spy(data, u_full, c, test, motion_jacobians=None):  # type: ignore[no-untyped-def]
        calls.append(test.tolist())
        return fold_score(data, u_full, c, test, motion_jacobians)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(ho, "fold_score", spy)
        with bf.fold_rule("contiguous"):
            solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(K_hint=s.K))
    assert calls and calls[:4] == [[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11]]
