"""Robust outlier rule, whole-capture pairing shifts and unusable solves (synthetic scenes)."""

import numpy as np
import pytest
import synth

from exocal.geometry import se3
from exocal.handeye import outliers
from exocal.handeye.outliers import PairingShiftError, UnusableSolveError
from exocal.handeye.pipeline import SolveOptions, solve_chain

NOISE_PX = 0.15
POS_TOL_MM = 0.5
STRONG_DIST = np.array([-0.35, 0.3, 0.0, 0.0, 0.0])  # a wide lens; the K file says none


def test_rule_never_rejects_below_the_median_and_states_its_threshold():
    rms = np.array([1.4, 2.6, 2.8, 2.84, 2.9, 3.0, 3.1, 3.3, 31.0])
    rule = outliers.outlier_rule(rms)
    assert rule.median_px == pytest.approx(2.9)
    assert rule.threshold_px >= rule.median_px * outliers.OUTLIER_MEDIAN_FACTOR
    assert rule.threshold_px == pytest.approx(max(rule.median_px + outliers.OUTLIER_MADS * rule.scale_px, 11.6))
    assert [r for r in rms if r > rule.threshold_px] == [31.0]
    assert "31.00 px > " in rule.reason(31.0) and "median 2.90 px" in rule.reason(31.0)


def test_rule_keeps_the_stragglers_real_fk_errors_leave():
    """Per-frame chain RMS of the ABB capture under a refined-K rigid fit (12 training frames): a tight core
    and frames at 2-4 x the median (robot FK errors, a far board with 9 corners). None is a mis-pairing."""
    rms = np.array([0.55, 0.6, 0.62, 0.66, 0.68, 0.69, 0.70, 0.72, 0.77, 1.77, 1.86, 2.6])
    rule = outliers.outlier_rule(rms)
    assert not [r for r in rms if r > rule.threshold_px]
    assert rule.threshold_px == pytest.approx(outliers.OUTLIER_MEDIAN_FACTOR * rule.median_px)
    assert outliers.OUTLIER_MEDIAN_FACTOR == outliers.PREFIT_MEDIAN_FACTOR  # one rule before and after selection
    assert outliers.outlier_rule(np.full(8, 0.01)).threshold_px == outliers.OUTLIER_MIN_PX  # sub-pixel frames stay


@pytest.mark.slow
def test_outlier_verdicts_are_the_same_across_folds():
    """Three mis-paired frames are rejected in every 4-fold training set that holds them, and nothing else."""
    rng = np.random.default_rng(6)
    s = synth.make_scene(rng, 20)
    obs = synth.observations(s, rng, NOISE_PX)
    Th = list(s.T_hand_in_world)
    Th[3], Th[11], Th[17] = Th[12], Th[2], Th[6]
    for fold in range(4):
        train = [i for i in range(20) if i % 4 != fold]
        out = solve_chain(obs, Th, synth.SIZE, SolveOptions(use_frames=train))
        rejected = {f.index for f in out.frames if f.reject_reason and f.reject_reason.startswith("outlier")}
        assert rejected == {3, 11, 17} & set(train), fold


def _shifted(shift: int, n: int = 16):
    """Image i shows the board at robot pose i + shift (a buffered camera): pair image i with pose i."""
    rng = np.random.default_rng(21)
    s = synth.make_scene(rng, n + 4)
    obs = synth.observations(s, rng, NOISE_PX)
    return s, [obs[i + shift] for i in range(2, n + 2)], [s.T_hand_in_world[i] for i in range(2, n + 2)]


@pytest.mark.slow
@pytest.mark.parametrize("shift", [1, -1, 2])
def test_whole_capture_pairing_shift_is_named(shift):
    _, obs, Th = _shifted(shift)
    with pytest.raises(PairingShiftError) as exc:
        solve_chain(obs, Th, synth.SIZE, SolveOptions())
    side = "later" if shift > 0 else "earlier"  # image i shows the board at robot pose i + shift
    assert f"images look paired with the robot pose {abs(shift)} {side}" in str(exc.value)


@pytest.mark.slow
def test_forced_pairing_shift_solves_as_recorded_with_a_warning():
    _, obs, Th = _shifted(1)
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions(force=True))
    assert any("images look paired with the robot pose 1" in w for w in out.warnings)


def test_correctly_paired_capture_raises_nothing():
    s, obs, Th = _shifted(0)
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions())
    assert se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0] < POS_TOL_MM
    assert not any("paired" in w for w in out.warnings)


def test_hopeless_reason_only_far_above_the_unusable_limit():
    pnp = [0.3] * 5  # limit max(20 x 0.3, 5) = 6 px
    assert outliers.hopeless_reason(4.0 * 6.0, pnp) is None  # unusable, but a candidate model might rescue it
    msg = outliers.hopeless_reason(4.0 * 6.0 + 0.1, pnp)
    assert msg is not None and "RMS 24.1 px" in msg and "pre-fit" in msg
    assert outliers.hopeless_reason(float("nan"), pnp) is not None


def test_unusable_reason_names_the_limits():
    assert outliers.unusable_reason(1.0, [0.3] * 5, 0.1, 0.01) is None
    msg = outliers.unusable_reason(295.0, [0.3] * 5, 0.1, 0.01)
    assert msg is not None and "RMS 295.0 px" in msg and "0.30 px" in msg
    msg = outliers.unusable_reason(1.0, [0.3] * 5, 2000.0, 0.01)
    assert msg is not None and "2000 mm" in msg


@pytest.mark.slow
def test_random_pairing_is_unusable_unless_forced():
    rng = np.random.default_rng(8)
    s = synth.make_scene(rng, 16)
    obs = synth.observations(s, rng, NOISE_PX)
    Th = [s.T_hand_in_world[i] for i in rng.permutation(16)]
    with pytest.raises((UnusableSolveError, PairingShiftError)) as exc:
        solve_chain(obs, Th, synth.SIZE, SolveOptions(reject_outliers=False))
    assert "unusable" in str(exc.value) or "paired" in str(exc.value)
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions(reject_outliers=False, force=True))
    assert any("unusable" in w for w in out.warnings)


@pytest.mark.slow
def test_a_K_without_distortion_does_not_make_border_frames_outliers():
    """A given K without the lens's distortion: the pre-fit refines fx..k2 so that it keeps the frames every
    refined-K model fits, and the model selection scores all of them (the ABB capture lost 4 of 16 here)."""
    from exocal.geometry.projection import intrinsics_vector
    from exocal.handeye.chain import Unknowns
    from exocal.handeye.closed_form import chain_motion
    from exocal.handeye.pipeline import PREFIT_FREE_INTRINSICS

    rng = np.random.default_rng(9)
    s = synth.make_scene(rng, 16, dist=STRONG_DIST)
    obs = synth.observations(s, rng, NOISE_PX)
    o = dict(enumerate(obs))
    B = {i: chain_motion(T, "eye_to_hand") for i, T in enumerate(s.T_hand_in_world)}
    u = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    _, _, rejected_fixed = outliers.fit_excluding_outliers(o, B, list(range(16)), u, True, True)  # type: ignore[arg-type]
    assert rejected_fixed  # the scene shows the failure: the given K alone calls distorted frames outliers
    _, used, rejected = outliers.fit_excluding_outliers(
        o,  # type: ignore[arg-type]
        B,
        list(range(16)),
        u,
        True,
        True,
        free_intrinsics=PREFIT_FREE_INTRINSICS,
    )
    assert not rejected and used == list(range(16))
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(K_hint=s.K))
    assert out.selection is not None and len(out.selection.chosen_score.heldout_frame_rms_px) == 16
    assert len(out.used) == 16


def test_reject_reason_names_the_missing_distortion_when_a_K_without_it_was_held_fixed():
    """Forced to keep a K file without distortion (fix_intrinsics), the frames the missing distortion bends
    are rejected: their reason names that cause beside a mis-pairing (it named only the pairing); with the
    intrinsics refined, a mis-paired image keeps the plain reason (the next test)."""
    rng = np.random.default_rng(9)
    s = synth.make_scene(rng, 16, dist=STRONG_DIST)
    obs = synth.observations(s, rng, NOISE_PX)
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(K_hint=s.K, fix_intrinsics=True))
    reasons = [f.reject_reason for f in out.frames if not f.used]
    assert reasons, "the scene should make the fixed K reject border frames"
    assert all(r is not None and r.endswith(outliers.FIXED_NO_DISTORTION + ")") for r in reasons)
    assert outliers.likely_cause(False) == outliers.WRONG_POSE
    rule = outliers.OutlierRule(1.0, 0.2, 2.0)
    assert rule.reason(3.0).endswith("image paired with the wrong robot pose?)")


@pytest.mark.slow
def test_reject_reason_keeps_the_plain_cause_when_the_intrinsics_hold_distortion_or_are_refined():
    """A mis-paired image names only the pairing when the K held fixed HAS distortion, or when the chosen model
    refines the intrinsics: the distortion cause is for a fixed K without any (test above)."""
    rng = np.random.default_rng(9)
    s = synth.make_scene(rng, 16, dist=STRONG_DIST)
    obs = synth.observations(s, rng, NOISE_PX)
    Th = list(s.T_hand_in_world)
    Th[5] = Th[12]  # image 5 paired with the robot pose of frame 12
    for opts in (
        SolveOptions(K_hint=s.K, dist_hint=s.dist, fix_intrinsics=True),  # the true distortion, held fixed
        SolveOptions(K_hint=s.K, fix_intrinsics=False),  # no distortion given, refined
    ):
        out = solve_chain(obs, Th, synth.SIZE, opts)
        reason = out.frames[5].reject_reason
        assert not out.frames[5].used and reason is not None and reason.startswith("outlier"), opts
        assert reason.endswith(outliers.WRONG_POSE + ")"), reason


def test_prefit_reason_does_not_claim_a_residual_above_the_threshold():
    """A frame the pre-fit rejected, kept out because the chosen model's check would leave too few frames, is
    below that model's threshold: its reason says so instead of "x px > y px" with x < y."""
    rule = outliers.OutlierRule(1.0, 0.2, 2.0)
    text = outliers.prefit_reason(1.5, rule, 3)
    assert "1.50 px, within 2.00 px" in text and "fewer than 3 frames" in text and ">" not in text


def test_poor_fit_is_warned_above_5x_what_the_frames_allow():
    assert outliers.poor_fit_warning(0.9, [0.1] * 5, False) is None  # under 1 px: never
    assert outliers.poor_fit_warning(2.0, [0.5] * 5, False) is None  # 4x
    w = outliers.poor_fit_warning(10.85, [1.77, 1.7, 1.9], True)
    assert w is not None and w.startswith(
        "poor fit: RMS 10.85 px, 6x what each frame alone allows (median PnP RMS 1.77"
    )
    assert "the given K was kept fixed" in w and "verify gate" in w
    other = outliers.poor_fit_warning(6.0, [1.0] * 3, False)
    assert other is not None and "pairing and units" in other and "K was kept" not in other


@pytest.mark.slow
def test_a_wrong_fixed_k_is_a_poor_fit_warning_not_a_quiet_solve():
    """fx 10 % off and kept fixed (--fix-intrinsics): the solve is usable but says the fit is poor and why."""
    rng = np.random.default_rng(3)
    s = synth.make_scene(rng, 12)
    obs = synth.observations(s, rng, 0.1)
    K_wrong = np.asarray(s.K, dtype=np.float64).copy()
    K_wrong[0, 0] *= 1.10
    out = solve_chain(
        obs, s.T_hand_in_world, synth.SIZE, SolveOptions(K_hint=K_wrong, fix_intrinsics=True, model_fk_errors=False)
    )
    assert any(w.startswith("poor fit") and "the given K was kept fixed" in w for w in out.warnings), out.warnings
    good = solve_chain(
        obs,
        s.T_hand_in_world,
        synth.SIZE,
        SolveOptions(K_hint=np.asarray(s.K), fix_intrinsics=True, model_fk_errors=False),
    )
    assert not any(w.startswith("poor fit") for w in good.warnings)
