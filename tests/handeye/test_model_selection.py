"""Model selection by held-out prediction: folds, the selected model, and what the solve reports."""

import functools
import os
import re

import numpy as np
import pytest
import synth

from exocal.errors import SolveError
from exocal.estimation import fork_pool
from exocal.geometry.kinematics import panda
from exocal.handeye import heldout, model_report
from exocal.handeye import model_selection as ms
from exocal.handeye.fk_smooth import RANDOM_FK_TOLERANCE, fk_near_rigid
from exocal.handeye.model_candidates import GIVEN, Candidate, CandidateScore, fk_variants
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


@pytest.mark.slow
def test_a_given_K_with_a_focal_length_off_is_refined_and_the_focal_length_named():
    rng = np.random.default_rng(21)
    s = synth.make_scene(rng, 16)
    obs = synth.observations(s, rng, NOISE_PX)
    K_long = np.asarray(s.K, dtype=np.float64).copy()
    K_long[0, 0] *= 1.08  # the K file's fx 8 % long
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(K_hint=K_long))
    assert out.model is not None and out.model.intrinsics != GIVEN
    msg = next((w for w in out.warnings if w.startswith("the given camera K predicts")), "")
    assert "the refined focal length fx is" in msg and "(-7." in msg and "no lens distortion" not in msg, out.warnings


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
        assert out.model is not None and out.model.free_scale and printed
        shown = re.search(r"printed at (\d+\.\d\d) % \(\+/- (\d\.\d\d) %\)", printed[0])
        assert shown is not None and abs(float(shown[1]) - 97.0) < 0.1, printed[0]


@pytest.fixture(scope="module")
def fk_scene():
    """16 poses with robot FK errors, a K hint (every candidate is tried) and joints (the FK model's prior)."""
    s, obs, Th = synth.fk_noisy_scene(5, 16)
    q = list(np.random.default_rng(6).uniform(-1.0, 1.0, (16, 7)))
    return s, obs, Th, q


def solve(scene, monkeypatch, parallel: bool, tasks: list[str] | None = None) -> tuple[SolveOutcome, list[int | None]]:
    """solve_chain with the fold fits in the pool (forked: the pool's child pids) or serial (no pool);
    ``tasks``: gets the kind of every task submitted to the pool ("fold", "fit": an FK-error fit ahead)."""
    s, obs, Th, q = scene
    children: list[int | None] = []
    start = fork_pool.ForkPool._start
    submit = fork_pool.ForkPool.submit

    def spy(self):
        start(self)
        children.append(self.pid)

    def spy_submit(self, task):
        if tasks is not None:
            tasks.append(task[0])
        return submit(self, task)

    with monkeypatch.context() as m:
        m.setattr(fork_pool, "free_cores", lambda: 1)  # a free core, no other thread: the pool forks
        m.setattr(fork_pool, "other_threads", lambda: 0)  # (earlier tests of the suite may leave idle ones)
        m.setattr(fork_pool.ForkPool, "_start", spy)
        m.setattr(fork_pool.ForkPool, "submit", spy_submit)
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
    ba, bb = a.selection.blend, b.selection.blend
    assert (ba is None) == (bb is None)
    if ba is not None and bb is not None:
        assert ba.fk_weight == bb.fk_weight and ba.tried == bb.tried
    for name in ("T_cam_in_mount", "T_board_in_mount", "K", "dist"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.refined.cov_params.tobytes() == b.refined.cov_params.tobytes()


def counting_fits(monkeypatch) -> list[Candidate]:
    """The candidates of every all-frames fit made in this process (a forked child counts its own)."""
    made: list[Candidate] = []
    fit = ms.fit

    def counted(data, u0, c, *args, **kwargs):
        made.append(c)
        return fit(data, u0, c, *args, **kwargs)

    monkeypatch.setattr(ms, "fit", counted)
    return made


def rigid_top_then_fk(out: SolveOutcome) -> tuple[Candidate, list[Candidate]]:
    """(best rigid candidate of the first scale choice, the FK-error candidates tried: its two priors)."""
    assert out.selection is not None
    scores = out.selection.scores
    first = [
        x for x in scores if not x.candidate.fk_errors and x.candidate.free_scale == scores[0].candidate.free_scale
    ]
    fk = [x.candidate for x in scores if x.candidate.fk_errors]
    assert len(fk) == 2
    return min(first, key=lambda x: x.heldout_rms_px).candidate, fk


def test_forked_fold_fits_give_the_serial_selection_bit_for_bit(fk_scene, monkeypatch):
    made = counting_fits(monkeypatch)
    serial, none = solve(fk_scene, monkeypatch, parallel=False)
    n_serial, made[:] = len(made), []
    tasks: list[str] = []
    forked, children = solve(fk_scene, monkeypatch, parallel=True, tasks=tasks)
    assert none == [] and len(children) == 1 and children[0] is not None  # one child, for the selection
    with pytest.raises(ChildProcessError):
        os.waitpid(children[0], os.WNOHANG)  # reaped
    assert serial.selection is not None and len(serial.selection.scores) == 6
    top, fk = rigid_top_then_fk(serial)
    assert fk == fk_variants(
        top, (True, False)
    )  # the best rigid one stayed the best: ahead used (the joint-space prior)
    assert tasks.count("fit") == 1 and tasks.count("fold") == 24  # the FK fit ahead, in the pool
    assert n_serial == 6 and len(made) in (5, 6)  # that fit here only if this process took it from the queue
    assert_same(serial, forked)
    monkeypatch.setattr(fork_pool, "ENABLED", False)  # switched off: the pool runs every fit here
    made[:] = []
    here, not_forked = solve(fk_scene, monkeypatch, parallel=True)
    assert not_forked == [None] and len(made) == 6  # the fit ahead ran here once, when its turn came
    assert_same(serial, here)


def test_a_fit_ahead_for_a_rigid_candidate_that_loses_is_dropped(fk_scene, monkeypatch):
    """The other scale choice wins: the FK-error fit started ahead from the first scale's best is not used."""
    fold_score = heldout.fold_score

    def other_scale_better(data, u_full, c, test, motion_jacobians=None):
        rms_f, n_f, u = fold_score(data, u_full, c, test, motion_jacobians)
        return (0.5 * rms_f if not c.fk_errors and not c.free_scale else rms_f), n_f, u

    monkeypatch.setattr(heldout, "fold_score", other_scale_better)  # forked after this: the child has it too
    made = counting_fits(monkeypatch)
    serial, _ = solve(fk_scene, monkeypatch, parallel=False)
    n_serial, made[:] = len(made), []
    tasks: list[str] = []
    forked, children = solve(fk_scene, monkeypatch, parallel=True, tasks=tasks)
    assert children and children[0] is not None
    top, fk = rigid_top_then_fk(serial)
    assert top.free_scale and fk == fk_variants(
        Candidate(False, top.intrinsics, False), (True, False)
    )  # not started ahead
    assert tasks.count("fit") == 1 and n_serial == 6
    assert made.count(fk[0]) == 1 and made.count(fk[1]) == 1  # the FK fits that count, here, from the winner
    # the halved rigid scores put the FK-error models ~2x behind: the random-FK rule (its offset test does not
    # call these errors smooth) must not leave the rigid chain out (fk_smooth.fk_near_rigid)
    sel = serial.selection
    assert sel is not None and sel.fk_offset_test is not None and not sel.fk_offset_test.smooth
    assert not sel.rigid_left_out and not sel.chosen.fk_errors
    assert "random per pose" not in model_report.summary(sel)
    assert_same(serial, forked)
    monkeypatch.setattr(fork_pool, "ENABLED", False)  # without a child the dropped fit never runs
    made[:] = []
    here, _ = solve(fk_scene, monkeypatch, parallel=True)
    assert len(made) == 6 and made.count(fk_variants(top, (True, False))[0]) == 0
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


def _scored(heldout_px: dict[Candidate, float]) -> list[CandidateScore]:
    return [CandidateScore(c, v, v, np.full(4, v)) for c, v in heldout_px.items()]


@pytest.mark.parametrize(
    ("fk_over_rigid", "expected"),
    [(1.08, True), (0.99 * (1.0 + RANDOM_FK_TOLERANCE), True), (1.01 * (1.0 + RANDOM_FK_TOLERANCE), False),
     (1.84, False)],
)  # fmt: skip
def test_random_fk_rule_needs_the_fk_models_near_the_rigid_ones(fk_over_rigid: float, expected: bool) -> None:
    """The random-FK rule may leave the rigid chain out only where an FK-error model predicts within
    RANDOM_FK_TOLERANCE of it: on an exact-FK sim trial whose F test fired on detection glitches, the FK-error
    models predicted 1.84x worse and the rule put the camera 0.099 mm off (rigid chain: 0.008 mm)."""
    rigid = Candidate(False, "k1k2", False)
    fk = Candidate(True, "k1k2", False, True)
    sel = _scored({rigid: 0.0328, fk: 0.0328 * fk_over_rigid, Candidate(False, "full", False): 0.0331})
    assert fk_near_rigid(sel) is expected


def test_random_fk_rule_needs_both_robot_models_scored() -> None:
    assert not fk_near_rigid(_scored({Candidate(True, "k1k2", False): 0.03}))
    assert not fk_near_rigid(_scored({Candidate(False, "k1k2", False): 0.03}))
    assert not fk_near_rigid(_scored({Candidate(False, "k1k2", False): 0.03, Candidate(True, "k1k2", False): np.inf}))
    assert not fk_near_rigid(_scored({Candidate(False, "k1k2", False): np.inf, Candidate(True, "k1k2", False): 0.03}))
