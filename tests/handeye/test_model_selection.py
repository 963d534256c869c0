"""Model selection by held-out prediction: folds, the selected model, and what the solve reports."""

import functools
import os

import numpy as np
import pytest
import synth

from exocal.errors import SolveError
from exocal.estimation import fork_pool
from exocal.geometry.kinematics import panda
from exocal.handeye import heldout, model_report
from exocal.handeye import model_selection as ms
from exocal.handeye.model_candidates import GIVEN, Candidate
from exocal.handeye.pipeline import SolveOptions, SolveOutcome, solve_chain

NOISE_PX = 0.15
DIST = np.array([-0.12, 0.08, 0.0, 0.0, 0.0])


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


@pytest.fixture(scope="module")
def fk_scene():
    """16 poses with robot FK errors, a K hint (every candidate is tried) and joints (the FK model's prior)."""
    s, obs, Th = synth.fk_noisy_scene(5, 16)
    q = list(np.random.default_rng(6).uniform(-1.0, 1.0, (16, 7)))
    return s, obs, Th, q


def solve(scene, monkeypatch, parallel: bool) -> tuple[SolveOutcome, list[int | None]]:
    """solve_chain with the fold fits in the pool (forked: the pool's child pids) or serial (no pool)."""
    s, obs, Th, q = scene
    children: list[int | None] = []
    start = fork_pool.ForkPool._start

    def spy(self):
        start(self)
        children.append(self.pid)

    with monkeypatch.context() as m:
        m.setattr(fork_pool, "free_cores", lambda: 1)  # a free core, no other thread: the pool forks
        m.setattr(fork_pool, "other_threads", lambda: 0)  # (earlier tests of the suite may leave idle ones)
        m.setattr(fork_pool.ForkPool, "_start", spy)
        m.setattr(ms, "select", functools.partial(ms.select, parallel=parallel))
        out = solve_chain(obs, Th, synth.SIZE, SolveOptions(K_hint=s.K), joint_positions=q, robot=panda())
    return out, children


def assert_same(a: SolveOutcome, b: SolveOutcome) -> None:
    assert a.selection is not None and b.selection is not None
    assert a.model == b.model and a.selection.chosen == b.selection.chosen
    assert [x.candidate for x in a.selection.scores] == [x.candidate for x in b.selection.scores]
    for x, y in zip(a.selection.scores, b.selection.scores, strict=True):
        assert x.heldout_rms_px.hex() == y.heldout_rms_px.hex()
        assert x.heldout_frame_rms_px.tobytes() == y.heldout_frame_rms_px.tobytes()
        assert x.in_sample_rms_px.hex() == y.in_sample_rms_px.hex()
    for name in ("T_cam_in_mount", "T_board_in_mount", "K", "dist"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.refined.cov_params.tobytes() == b.refined.cov_params.tobytes()


def test_forked_fold_fits_give_the_serial_selection_bit_for_bit(fk_scene, monkeypatch):
    serial, none = solve(fk_scene, monkeypatch, parallel=False)
    forked, children = solve(fk_scene, monkeypatch, parallel=True)
    assert none == [] and len(children) == 1 and children[0] is not None  # one child, for the selection
    with pytest.raises(ChildProcessError):
        os.waitpid(children[0], os.WNOHANG)  # reaped
    assert serial.selection is not None and len(serial.selection.scores) == 5
    assert any(x.candidate.fk_errors for x in serial.selection.scores)
    assert_same(serial, forked)
    monkeypatch.setattr(fork_pool, "ENABLED", False)  # switched off: the pool runs every fold fit here
    here, not_forked = solve(fk_scene, monkeypatch, parallel=True)
    assert not_forked == [None]
    assert_same(serial, here)


def test_a_failing_fold_fit_scores_its_candidate_inf_in_the_child_as_in_serial(fk_scene, monkeypatch):
    fold_fit = heldout.fold_fit

    def flaky(data, u0, c, motion_jacobians=None):
        if c.fk_errors and data.n_frames == 12 and np.array_equal(data.B[0], fk_scene[2][0]):
            raise SolveError("a fold's solve diverged")  # folds 1..3 train on frame 0: fold 1 fails
        if c.intrinsics == "k1k2" and not c.free_scale:
            raise np.linalg.LinAlgError("singular")
        return fold_fit(data, u0, c, motion_jacobians)

    monkeypatch.setattr(heldout, "fold_fit", flaky)  # forked after this: the child has it too
    serial, _ = solve(fk_scene, monkeypatch, parallel=False)
    forked, children = solve(fk_scene, monkeypatch, parallel=True)
    assert children and children[0] is not None
    assert serial.selection is not None
    fk = [x for x in serial.selection.scores if x.candidate.fk_errors]
    assert fk and fk[0].heldout_rms_px == np.inf
    per = fk[0].heldout_frame_rms_px  # fold 0 was scored before fold 1 failed
    assert np.isfinite(per[0::4]).all() and not np.isfinite(per[1::4]).any()
    assert serial.model is not None and not serial.model.fk_errors
    assert_same(serial, forked)
