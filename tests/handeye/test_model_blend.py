"""The blend of the rigid-chain and FK-error fits: blended parameters, its held-out score from the candidates'
fold fits, the blended fit's residuals and covariance, and when it replaces the chosen model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import synth

from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector
from exocal.handeye import closed_form as handeye
from exocal.handeye import heldout, model_blend, model_fit
from exocal.handeye import model_selection as ms
from exocal.handeye.chain import Unknowns
from exocal.handeye.model_candidates import Candidate, CandidateScore
from exocal.handeye.observations import chain_data

K_FOLDS = 4
#: Blending code against the candidates' own scores: the same arithmetic on the same fold fits.
SAME_PX = 1e-9


@pytest.fixture(scope="module")
def scored():
    """16 poses with robot FK errors: chain data, the rigid and FK-error fits (k1k2, scale free), their scores."""
    s, obs, Th = synth.fk_noisy_scene(5, 16)
    data = chain_data([o for o in obs if o is not None], [handeye.chain_motion(T, s.mode) for T in Th])
    u0 = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    rc, fc = Candidate(False, "k1k2", True), Candidate(True, "k1k2", True)
    fr = ms.fit(data, u0, rc)
    ff = ms.fit(data, fr.refined.unknowns, fc)
    scores = []
    for c, f in ((rc, fr), (fc, ff)):
        us: list[heldout.FoldFit] = []
        rms, frame_rms = heldout.heldout(data, f.refined.unknowns, c, K_FOLDS, None, us)
        scores.append(CandidateScore(c, rms, 0.0, frame_rms, None, tuple(us)))
    return data, fr, ff, scores


def test_blend_unknowns_goes_the_weight_of_the_way_along_the_geodesic():
    rng = np.random.default_rng(3)
    for _ in range(10):
        a = Unknowns(se3.random_pose(rng), se3.random_pose(rng), rng.normal(size=9), 1.01)
        b = Unknowns(se3.random_pose(rng), se3.random_pose(rng), rng.normal(size=9), 0.99)
        for w, want in ((0.0, a), (1.0, b)):
            u = model_blend.blend_unknowns(a, b, w)
            np.testing.assert_allclose(u.T_cam_in_mount, want.T_cam_in_mount, atol=1e-12)
            np.testing.assert_allclose(u.T_board_in_mount, want.T_board_in_mount, atol=1e-12)
            np.testing.assert_allclose(u.intrinsics, want.intrinsics, atol=1e-12)
        w = 0.25
        u = model_blend.blend_unknowns(a, b, w)
        for name in ("T_cam_in_mount", "T_board_in_mount"):
            Ta, Tu, Tb = getattr(a, name), getattr(u, name), getattr(b, name)
            whole = se3.rotation_angle_rad(Ta[:3, :3].T @ Tb[:3, :3])
            assert se3.rotation_angle_rad(Ta[:3, :3].T @ Tu[:3, :3]) == pytest.approx(w * whole, abs=1e-9)
            assert se3.rotation_angle_rad(Tu[:3, :3].T @ Tb[:3, :3]) == pytest.approx((1 - w) * whole, abs=1e-9)
            np.testing.assert_allclose(Tu[:3, 3], Ta[:3, 3] + w * (Tb[:3, 3] - Ta[:3, 3]), atol=1e-12)
        assert u.board_scale == pytest.approx(0.75 * 1.01 + 0.25 * 0.99)


def test_the_blend_score_at_its_ends_is_each_candidates_own_held_out_score(scored):
    """The stored fold fits are the ones each candidate was scored with, fold for fold."""
    data, _, _, (r, f) = scored
    for w, s in ((0.0, r), (1.0, f)):
        rms, frame_rms = model_blend.blend_score(data, r, f, w)
        assert rms == pytest.approx(s.heldout_rms_px, abs=SAME_PX)
        np.testing.assert_allclose(frame_rms, s.heldout_frame_rms_px, atol=SAME_PX)


def test_score_blends_tries_every_weight_and_keeps_the_best(scored):
    data, _, _, (r, f) = scored
    b = model_blend.score_blends(data, r, f)
    assert b is not None
    assert [t[0] for t in b.tried] == [0.0, *model_blend.WEIGHTS, 1.0]
    assert b.heldout_rms_px == min(t[1] for t in b.tried) and (b.fk_weight, b.heldout_rms_px) in b.tried
    for w, rms in b.tried[1:-1]:
        assert rms == pytest.approx(model_blend.blend_score(data, r, f, w)[0], abs=SAME_PX)
    no_folds = dataclasses.replace(r, fold_fits=())  # a failed fold: nothing to blend
    assert model_blend.score_blends(data, no_folds, f) is None
    other = dataclasses.replace(f, fold_fits=tuple((t[::-1], u) for t, u in f.fold_fits))  # other held-out sets
    assert model_blend.score_blends(data, r, other) is None


def test_best_blend_needs_the_partner_and_must_beat_the_chosen_model(scored):
    data, _, _, (r, f) = scored
    assert model_blend.best_blend(data, [r], r.candidate) is None  # no FK-error fit scored
    best_of_all = min(t[1] for t in model_blend.score_blends(data, r, f).tried)
    unbeatable = dataclasses.replace(r, heldout_rms_px=0.5 * best_of_all)
    assert model_blend.best_blend(data, [unbeatable, f], r.candidate) is None
    # both ends made bad: an interior weight wins (the fold fits, hence the blends' scores, are unchanged)
    bad_r = dataclasses.replace(r, heldout_rms_px=10.0 * best_of_all)
    bad_f = dataclasses.replace(f, heldout_rms_px=10.0 * best_of_all)
    b = model_blend.best_blend(data, [bad_r, bad_f], r.candidate)
    assert b is not None and b.fk_weight in model_blend.WEIGHTS
    assert b.rigid == r.candidate and b.fk == f.candidate


def test_blended_fit_residuals_and_covariance(scored):
    data, fr, ff, _ = scored
    assert ff.fk is not None
    for w in (0.0, 1.0):  # the ends reproduce each fit's own residuals
        refined, fk = model_blend.blend_fits(data, fr.refined, ff.fk, w)
        end = fr.refined if w == 0.0 else ff.refined
        assert refined.rms_px == pytest.approx(end.rms_px, rel=1e-9)
        own = fr.refined.rms_px if w == 0.0 else ff.fk.corrected_rms_px  # deviations times w, on B_i exp6(d_i)
        assert fk.corrected_rms_px == pytest.approx(own, rel=1e-9)
    refined, fk = model_blend.blend_fits(data, fr.refined, ff.fk, 0.5)
    assert refined.param_names == fr.refined.param_names == ff.refined.param_names
    np.testing.assert_allclose(refined.cov_params, 0.5 * (fr.refined.cov_params + ff.refined.cov_params))
    np.testing.assert_allclose(
        refined.cov_cam_in_mount, 0.5 * (fr.refined.cov_cam_in_mount + ff.refined.cov_cam_in_mount)
    )
    np.testing.assert_allclose(fk.deviations, 0.5 * ff.fk.deviations)
    assert fk.sigma_fk_pos_mm == ff.fk.sigma_fk_pos_mm  # the robot's estimated FK error: the FK-error fit's
    u = model_blend.blend_unknowns(fr.refined.unknowns, ff.refined.unknowns, 0.5)
    rms, _, _ = heldout.predict_rms(data, u)
    assert refined.rms_px == pytest.approx(rms, rel=1e-12)  # the rigid-chain prediction of the blend


def test_refit_of_a_blend_refits_both_fits_and_keeps_the_weight(scored):
    data, fr, ff, _ = scored
    fit = ms.blended(data, fr, ff, 0.25)
    sub = data.subset(np.arange(1, data.n_frames))
    c = Candidate(True, "k1k2", True)
    again = model_fit.refit(sub, fit, c)
    assert again.blend_of is not None and again.blend_of[2] == 0.25
    r2 = ms.fit(sub, fr.refined.unknowns, Candidate(False, "k1k2", True))
    f2 = ms.fit(sub, ff.refined.unknowns, c)
    want = model_blend.blend_unknowns(r2.refined.unknowns, f2.refined.unknowns, 0.25)
    np.testing.assert_allclose(again.refined.unknowns.T_cam_in_mount, want.T_cam_in_mount, atol=1e-12)
    np.testing.assert_allclose(again.refined.unknowns.intrinsics, want.intrinsics, atol=1e-9)


@pytest.fixture(scope="module")
def blend_scene():
    """16 poses with robot FK errors where a blend predicts the held-out frames best (seed 8: rigid chosen, the
    blend at FK weight 0.5 scores 0.826 px vs 0.879 px rigid and 0.885 px FK errors)."""
    s, obs, Th = synth.fk_noisy_scene(8, 16)
    data = chain_data([o for o in obs if o is not None], [handeye.chain_motion(T, s.mode) for T in Th])
    u0 = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    return s, obs, Th, data, u0


def test_select_returns_the_blend_only_where_fk_errors_are_evident(blend_scene):
    _, _, _, data, u0 = blend_scene
    base, fks = [Candidate(False, "k1k2", True)], [False, True]
    seen = []

    def evident(answer: bool):
        def check(rigid):
            seen.append(rigid.param_names)
            return answer

        return check

    sel, fit = ms.select(data, u0, base, fks, parallel=False, fk_evident=evident(True))
    assert sel.blend is not None and fit.blend_of is not None and seen
    assert sel.heldout_rms_px == sel.blend.heldout_rms_px < min(s.heldout_rms_px for s in sel.scores)
    r, f, w = fit.blend_of
    assert w == sel.blend.fk_weight and r.fk is None and f.fk is not None
    want = model_blend.blend_unknowns(r.refined.unknowns, f.refined.unknowns, w)
    np.testing.assert_allclose(fit.refined.unknowns.T_cam_in_mount, want.T_cam_in_mount, atol=1e-12)
    pure, pure_fit = ms.select(data, u0, base, fks, parallel=False, fk_evident=evident(False))
    assert pure.blend is None and pure_fit.blend_of is None  # no FK errors in evidence: the chosen model alone
    assert pure.chosen == sel.chosen and pure.heldout_rms_px == pure.chosen_score.heldout_rms_px


def test_a_solve_records_its_blend_in_calibration_json(blend_scene):
    from exocal.handeye import result as calibration
    from exocal.handeye.pipeline import SolveOptions, solve_chain

    s, obs, Th, _, _ = blend_scene
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions(K_hint=s.K, fix_intrinsics=False, dist_model="k1k2"))
    assert out.selection is not None and out.selection.blend is not None
    b = out.selection.blend
    assert out.fk_weight == b.fk_weight and out.model_label == model_blend.label(b)
    assert out.model_label.startswith(
        f"rigid chain and per-pose FK errors blended at FK weight {b.fk_weight:.2f}, K refined"
    )
    cal = calibration.build_result(out, s.board, [f"{i}.png" for i in range(len(obs))], synth.SIZE, None)
    rec = cal.model_selection.blend
    assert rec is not None and rec.fk_errors_weight == b.fk_weight and rec.heldout_rms_px == b.heldout_rms_px
    assert rec.weights_tried == [t[0] for t in b.tried] and rec.intrinsics == "k1k2"
    assert rec.fk_prior == "hand_pose"  # no joints: the per-axis prior
    fk_rows = [c for c in cal.model_selection.candidates if c.robot == "fk_errors"]
    assert fk_rows and all(c.fk_prior == "hand_pose" for c in fk_rows)
    assert "blended at FK weight" in cal.model_selection.summary
    assert cal.rms_reprojection_px <= cal.rms_chain_px  # the blend's own residual: deviations times the weight
    assert cal.robot_fk_sigma_mm is not None


def test_an_eye_in_hand_solve_blends_and_writes_its_poses():
    """The blend is mode-agnostic (it blends the chain's two mount poses): an eye-in-hand capture with robot FK
    errors (0.5 mm / 0.03 deg per pose; seed 0 blends) gives T_cam_hand / T_world_board and the blend record."""
    from exocal.handeye import result as calibration
    from exocal.handeye.pipeline import SolveOptions, solve_chain

    rng = np.random.default_rng(0)
    s = synth.make_scene(rng, 16, mode="eye_in_hand")
    obs = synth.observations(s, rng, 0.1)
    Th = [
        T @ se3.make_T(se3.rotvec_to_R(rng.normal(0, synth.FK_ROT_RAD, 3)), rng.normal(0, synth.FK_POS_M, 3))
        for T in s.T_hand_in_world
    ]
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions(mode="eye_in_hand"))
    assert out.selection is not None and out.selection.blend is not None
    cal = calibration.build_result(out, s.board, [f"{i}.png" for i in range(16)], synth.SIZE, None)
    assert cal.T_cam_hand is not None and cal.T_world_board is not None and cal.model_selection is not None
    assert cal.model_selection.blend is not None and cal.model_selection.blend.fk_errors_weight == out.fk_weight
    assert se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0] < 3 * out.sigma_cam_in_mount.pos_mm


def test_every_fk_error_fit_is_blended_with_its_own_rigid_chain_and_the_best_blend_wins(monkeypatch):
    """Each scored FK-error candidate (either prior) is blended with the rigid chain of its intrinsics and scale
    choice, where that was scored; the best-predicting blend is returned when it beats the chosen model."""
    from exocal.handeye.model_candidates import Candidate, CandidateScore

    r, f_joint, f_pose = (
        Candidate(False, "k1k2", False),
        Candidate(True, "k1k2", False, True),
        Candidate(True, "k1k2", False),
    )
    lone = Candidate(True, "full", False)  # its rigid chain was not scored: never blended
    seen: list[tuple[Candidate, Candidate]] = []
    blend_px = {f_joint: 0.75, f_pose: 0.7}

    def fake(data, a, b):  # type: ignore[no-untyped-def]
        seen.append((a.candidate, b.candidate))
        v = blend_px[b.candidate]
        return model_blend.Blend(a.candidate, b.candidate, 0.5, v, np.full(4, v), ((0.0, 1.0), (0.5, v), (1.0, 0.9)))

    monkeypatch.setattr(model_blend, "score_blends", fake)
    held = {r: 1.0, f_joint: 0.9, f_pose: 0.8, lone: 0.65}
    scores = [CandidateScore(c, v, v, np.full(4, v)) for c, v in held.items()]
    b = model_blend.best_blend(None, scores, r)  # type: ignore[arg-type]
    assert sorted(seen, key=str) == sorted([(r, f_joint), (r, f_pose)], key=str)
    assert b is not None and (b.rigid, b.fk, b.heldout_rms_px) == (r, f_pose, 0.7)
    assert model_blend.best_blend(None, scores, lone) is None  # type: ignore[arg-type]  # no blend beats 0.65


def test_no_blend_when_a_pure_model_of_some_pair_predicts_best(monkeypatch):
    """Rigid 0.81 chosen by the tie rule, per-axis FK 0.80 alone best (its pair's best weight is 1), rigid +
    joint-space FK blended 0.805: that blend beats the chosen model but not the per-axis FK model: no blend."""
    from exocal.handeye.model_candidates import Candidate, CandidateScore

    r, f_joint, f_pose = (
        Candidate(False, "k1k2", False),
        Candidate(True, "k1k2", False, True),
        Candidate(True, "k1k2", False),
    )
    held = {r: 0.81, f_joint: 0.9, f_pose: 0.8}
    ends = {f_joint: (0.5, 0.805), f_pose: (1.0, 0.8)}

    def fake(data, a, b):  # type: ignore[no-untyped-def]
        w, v = ends[b.candidate]
        return model_blend.Blend(a.candidate, b.candidate, w, v, np.full(4, v), ((0.0, 0.81), (w, v)))

    monkeypatch.setattr(model_blend, "score_blends", fake)
    scores = [CandidateScore(c, v, v, np.full(4, v)) for c, v in held.items()]
    assert model_blend.best_blend(None, scores, r) is None  # type: ignore[arg-type]
    ends[f_pose] = (1.0, 0.81)  # now the joint-space blend predicts best of all: it is the result
    b = model_blend.best_blend(None, scores, r)  # type: ignore[arg-type]
    assert b is not None and (b.fk, b.fk_weight) == (f_joint, 0.5)


def test_a_blend_of_another_scale_choice_replaces_the_simpler_chosen_model(monkeypatch):
    """The tie rule may choose the rigid chain at scale fixed while the FK-error model was fitted at scale free:
    the blend of the scale-free pair is still tried, and the chosen model becomes its better end."""
    from exocal.handeye.model_candidates import Candidate, CandidateScore

    r_fixed, r_free, f_free = (
        Candidate(False, "full", False),
        Candidate(False, "full", True),
        Candidate(True, "full", True),
    )
    monkeypatch.setattr(
        model_blend,
        "score_blends",
        lambda data, a, b: model_blend.Blend(a.candidate, b.candidate, 0.5, 0.3, np.full(4, 0.3), ((0.5, 0.3),)),
    )
    held = {r_free: 0.3818, r_fixed: 0.3859, f_free: 0.3896}
    scores = [CandidateScore(c, v, v, np.full(4, v)) for c, v in held.items()]
    b = model_blend.best_blend(None, scores, r_fixed)  # type: ignore[arg-type]
    assert b is not None and (b.rigid, b.fk) == (r_free, f_free)
    assert model_blend.end_of(b, scores, r_fixed) == r_free
    assert model_blend.end_of(b, scores, f_free) == f_free


def test_the_blend_label_names_the_joint_space_prior():
    from exocal.handeye.model_candidates import Candidate

    r, f_joint = Candidate(False, "k1k2", False), Candidate(True, "k1k2", False, True)
    assert "in joint space blended" in model_blend.label(
        model_blend.Blend(r, f_joint, 0.5, 0.7, np.full(4, 0.7), ((0.0, 1.0), (0.5, 0.7), (1.0, 0.8)))
    )
