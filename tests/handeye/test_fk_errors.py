"""handeye.fk_errors: joint solve with per-pose robot FK deviations (synthetic scenes, known truth)."""

import json
from pathlib import Path

import numpy as np
import pytest
import synth

from exocal import boards
from exocal.geometry import se3
from exocal.geometry.kinematics import RobotModel, panda
from exocal.geometry.projection import intrinsics_vector
from exocal.geometry.se3 import Array
from exocal.handeye.chain import ChainData, ChainModel, Unknowns
from exocal.handeye.closed_form import chain_motion
from exocal.handeye.fk_deviation import DeviationModel, SchurSystem
from exocal.handeye.fk_errors import JOINT_PRIOR_EPS, FKRefineResult, motion_jacobians, refine_with_fk_errors
from exocal.handeye.observations import chain_data
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.schema.board import BoardSpec
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation


@pytest.mark.slow
def test_fk_errors_are_modelled_better_than_a_rigid_chain():
    errs = {"rigid": [], "fk": []}
    sig = []
    for seed in range(3):
        s, obs, Th = synth.fk_noisy_scene(seed)
        rigid = solve_chain(obs, Th, synth.SIZE, SolveOptions(model_fk_errors=False))
        fk = solve_chain(obs, Th, synth.SIZE, SolveOptions())
        errs["rigid"].append(se3.pose_error(rigid.T_cam_in_mount, s.T_cam_in_mount)[0])
        errs["fk"].append(se3.pose_error(fk.T_cam_in_mount, s.T_cam_in_mount)[0])
        sig.append((fk.fk_sigma_pos_mm, fk.fk_sigma_rot_deg))
        assert fk.fk_test_F is not None and fk.fk_test_F > 10.0 and fk.fk_sigma_pos_mm is not None
        assert any("forward kinematics disagree" in w for w in fk.warnings) == (fk.fk_sigma_pos_mm > 0.5)
    assert np.mean(errs["fk"]) < 0.5 * np.mean(errs["rigid"]), errs
    pos_mm, rot_deg = np.mean(sig, axis=0)
    assert 0.5 * synth.FK_POS_M * 1000 < pos_mm < 1.5 * synth.FK_POS_M * 1000  # the FK error level is estimated
    assert 0.5 * np.degrees(synth.FK_ROT_RAD) < rot_deg < 1.5 * np.degrees(synth.FK_ROT_RAD)


@pytest.mark.slow
def test_accurate_robot_keeps_the_rigid_chain():
    """No FK error: the excess test stays near 1 and the rigid chain (more efficient then) is kept."""
    for seed in range(3):
        rng = np.random.default_rng(seed + 4)
        s = synth.make_scene(rng, 15)
        out = solve_chain(synth.observations(s, rng, 0.1), s.T_hand_in_world, synth.SIZE, SolveOptions())
        assert out.fk_test_F is not None and out.fk_test_F < 2.0
        assert out.fk_sigma_pos_mm is None
        rigid = solve_chain(synth.observations(s, np.random.default_rng(seed + 4), 0.1), s.T_hand_in_world,
                            synth.SIZE, SolveOptions(model_fk_errors=False))  # fmt: skip
        assert rigid.fk_sigma_pos_mm is None


def test_fk_model_on_an_accurate_robot_finds_little_error():
    rng = np.random.default_rng(4)
    s = synth.make_scene(rng, 15)
    obs = synth.observations(s, rng, 0.1)
    rigid = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(model_fk_errors=False))
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in s.T_hand_in_world])
    fk = refine_with_fk_errors(data, rigid.refined.unknowns, (0, 1, 2, 3, 4, 5, 6, 7, 8), True)
    assert (
        se3.pose_error(fk.refined.unknowns.T_cam_in_mount, s.T_cam_in_mount)[0] < 3.0 * rigid.sigma_cam_in_mount.pos_mm
    )
    assert fk.sigma_fk_pos_mm < 0.05 and fk.sigma_fk_rot_deg < 0.02  # vs 0.5 mm / 0.03 deg injected above
    assert fk.deviation_pos_mm.shape == (15,)


def test_motion_jacobians_match_small_joint_steps():
    from exocal.geometry.kinematics import panda
    from exocal.handeye.fk_errors import motion_jacobians

    arm = panda()
    rng = np.random.default_rng(3)
    q = [rng.uniform(arm.lower_rad + 0.3, arm.upper_rad - 0.3) for _ in range(3)]
    for mode in ("eye_to_hand", "eye_in_hand"):
        J = motion_jacobians(arm, q, mode)
        assert J.shape == (3, 6, 7)
        dq = rng.normal(0, 1e-5, 7)
        B = chain_motion(arm.T_hand_in_world(q[0]), mode)
        B2 = chain_motion(arm.T_hand_in_world(q[0] + dq), mode)
        np.testing.assert_allclose(se3.log6((se3.invert(B) @ B2)[None])[0], J[0] @ dq, atol=1e-9)


def _panda_capture(
    rng: np.random.Generator, px_noise: float, joint_noise_rad: float
) -> tuple[list[BoardObservation], list[np.ndarray], np.ndarray, RobotModel, BoardSpec]:
    """Robot poses from joints (Panda FK, examples/panda_calib_poses.json), the board's corners projected with
    ``px_noise`` [px] and the joints recorded off by ``joint_noise_rad``: (observations, recorded joints (7,)
    [rad], T_cam_in_world, the arm, the board)."""
    arm = panda()
    poses = np.array(
        json.loads((Path(__file__).parents[2] / "examples" / "panda_calib_poses.json").read_text())["poses"]
    )
    T_A = synth.look_at(np.array([1.31, 0.74, 0.83]), np.array([0.45, 0.2, 0.45]))
    T_C = se3.make_T(se3.rpy_to_R([1.6, 0.0, 1.6]), [0.071, 0.012, 0.083])
    spec = boards.load_board("even-larger-4x4")
    X = boards.geometry(spec).all_corners
    obs, q_rec = [], []
    for q in poses:
        T = se3.invert(T_A) @ arm.T_hand_in_world(q) @ T_C
        uv = pnp.project(X, T, synth.K_TRUE, np.zeros(5))
        if T[2, 2] > -0.2 or (uv < 0).any() or (uv[:, 0] > 1920).any() or (uv[:, 1] > 1080).any():
            continue
        obs.append(BoardObservation(spec, np.array(spec.ids), X, uv + rng.normal(0, px_noise, uv.shape)))
        q_rec.append(q + rng.normal(0, joint_noise_rad, 7))
    return obs, q_rec, T_A, arm, spec


@pytest.mark.slow
def test_joint_space_prior_recovers_the_joint_noise_level():
    """Robot poses from joints (Panda FK), recorded joints off by 2e-4 rad: the joint sigma is estimated by the
    FK-error model forced with its joint-space prior (every choice forced); the default scores both priors."""
    obs, q_rec, T_A, arm, spec = _panda_capture(np.random.default_rng(0), 0.05, 2e-4)
    assert len(obs) >= 10
    Th = [arm.T_hand_in_world(q) for q in q_rec]
    forced = SolveOptions(model_fk_errors=True, dist_model="k1k2", assume_exact_board=True)
    out = solve_chain(obs, Th, synth.SIZE, forced, joint_positions=q_rec, robot=arm)
    assert out.fk_sigma_joint_rad is not None and 1e-4 < out.fk_sigma_joint_rad < 3e-4
    rigid = solve_chain(obs, Th, synth.SIZE, SolveOptions(model_fk_errors=False))
    assert se3.pose_error(out.T_cam_in_mount, T_A)[0] < se3.pose_error(rigid.T_cam_in_mount, T_A)[0]
    default = solve_chain(obs, Th, synth.SIZE, SolveOptions(), joint_positions=q_rec, robot=arm)
    assert default.selection is not None
    fk = [s for s in default.selection.scores if s.candidate.fk_errors]
    assert sorted(s.candidate.joint_prior for s in fk) == [False, True]  # both priors, one intrinsics choice
    assert len({(s.candidate.intrinsics, s.candidate.free_scale) for s in fk}) == 1
    assert se3.pose_error(default.T_cam_in_mount, T_A)[0] < se3.pose_error(rigid.T_cam_in_mount, T_A)[0]
    from exocal.handeye import result as calibration

    rec = calibration.build_result(default, spec, [f"{i}.png" for i in range(len(obs))], synth.SIZE, None)
    assert rec.model_selection is not None
    priors = {(c.robot, c.fk_prior) for c in rec.model_selection.candidates}
    assert priors == {("rigid", None), ("fk_errors", "joints"), ("fk_errors", "hand_pose")}


@pytest.fixture(scope="module")
def fk_dominated() -> tuple[ChainData, Array, FKRefineResult, Unknowns]:
    """The FK-error fit (joint-space prior, K refined with k1k2, scale fixed) of a capture whose FK errors
    dominate: 2e-4 rad of joint noise, 0.01 px of corner noise (data, (F, 6, 7) motion Jacobians, fit, and the
    start it was fitted from: its parameters are increments about that)."""
    obs, q_rec, _, arm, _ = _panda_capture(np.random.default_rng(1), 0.01, 2e-4)
    Th = [arm.T_hand_in_world(q) for q in q_rec]
    rigid = solve_chain(obs, Th, synth.SIZE, SolveOptions(model_fk_errors=False, dist_model="k1k2",
                                                          assume_exact_board=True))  # fmt: skip
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in Th])
    J = motion_jacobians(arm, q_rec, "eye_to_hand")
    u0 = rigid.refined.unknowns
    return data, J, refine_with_fk_errors(data, u0, K1K2, False, motion_jacobians=J), u0


#: The refined intrinsics of the k1k2 model: fx, fy, cx, cy, k1, k2.
K1K2 = (0, 1, 2, 3, 4, 5)


def _normal_equations(data: ChainData, J: Array, fk: FKRefineResult, u0: Unknowns) -> SchurSystem:
    """The normal equations at the fit's solution under its final variance components, in the fit's own
    parameters (increments about its start ``u0``)."""
    u = fk.refined.unknowns
    pb = DeviationModel(data, u0, K1K2, False)
    x = ChainModel(data, u0, K1K2, False).x0()
    for k, (T0, T) in enumerate([(u0.T_cam_in_mount, u.T_cam_in_mount), (u0.T_board_in_mount, u.T_board_in_mount)]):
        x[6 * k : 6 * k + 3] = se3.R_to_rotvec(T0[:3, :3].T @ T[:3, :3])
        x[6 * k + 3 : 6 * k + 6] = T0[:3, :3].T @ (T[:3, 3] - T0[:3, 3])
    x[12:18] = u.intrinsics[list(K1K2)]
    D = se3.exp6(fk.deviations)
    assert fk.sigma_fk_joint_rad is not None
    G = np.einsum("fik,fjk->fij", J, J) + JOINT_PRIOR_EPS * np.eye(6)[None]
    info = np.linalg.inv(G) * (fk.refined.sigma2_px2 / fk.sigma_fk_joint_rad**2)
    _, r, d = pb.cost(x, D, info)
    return pb.normal_equations(x, D, r, d, info)


def test_fk_solve_converges_where_fk_errors_dominate(
    fk_dominated: tuple[ChainData, Array, FKRefineResult, Unknowns],
) -> None:
    """The generalised-EM rounds after the first take 2 steps each; the last one iterates to convergence. Without
    it the solution stopped short where the FK errors dominate the corner noise (measured, docs/benchmarks.md
    stop 18: camera rotation errors 2-4x their reported 1-sigma). At the solution a full Gauss-Newton step moves
    no global by more than STEP_SIGMAS of its 1-sigma."""
    data, J, fk, u0 = fk_dominated
    ne = _normal_equations(data, J, fk, u0)
    dg, _ = ne.step(0.0)
    sigma = np.sqrt(np.diag(fk.refined.cov_params))
    assert np.max(np.abs(dg) / sigma) < STEP_SIGMAS, np.abs(dg) / sigma


#: At a converged solution the remaining Gauss-Newton step, in 1-sigmas of each global (without a converged
#: last round it was 0.69 here).
STEP_SIGMAS = 0.02


def test_fk_covariance_is_the_marginal_of_the_joint_problem(
    fk_dominated: tuple[ChainData, Array, FKRefineResult, Unknowns],
) -> None:
    """The globals' covariance (less the static floor) is s_px^2 times the globals block of the inverse of the whole
    normal matrix (globals and every frame's deviation, prior included): the Schur complement, undamped (it was
    the last damped step's, up to 35x off in some entries here)."""
    data, J, fk, u0 = fk_dominated
    ne = _normal_equations(data, J, fk, u0)
    P, F = ne.Hgg.shape[0], data.n_frames
    H = np.zeros((P + 6 * F, P + 6 * F))
    H[:P, :P] = ne.Hgg
    for f in range(F):
        H[P + 6 * f : P + 6 * f + 6, P + 6 * f : P + 6 * f + 6] = ne.U[f]
        H[:P, P + 6 * f : P + 6 * f + 6] = ne.W[f]
        H[P + 6 * f : P + 6 * f + 6, :P] = ne.W[f].T
    marginal = fk.refined.sigma2_px2 * np.linalg.inv(H)[:P, :P]
    static = fk.refined.cov_params_static
    assert static is not None
    np.testing.assert_allclose(fk.refined.cov_params - static, marginal, rtol=1e-6, atol=0.0)


def test_fk_solve_stopped_at_its_iteration_cap_says_so():
    s, obs, Th = synth.fk_noisy_scene(0, 12)
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in Th])
    init = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    capped = refine_with_fk_errors(data, init, max_iterations=1)
    assert not capped.converged and any("`max_iterations` = 1" in w for w in capped.refined.warnings)
    full = refine_with_fk_errors(data, init)
    assert full.converged and full.refined.warnings == ()
    assert full.iterations > capped.iterations
    assert full.final_cost_per_obs < full.initial_cost_per_obs


def test_fk_solve_whose_last_round_reaches_its_cap_says_so(
    fk_dominated: tuple[ChainData, Array, FKRefineResult, Unknowns],
) -> None:
    """``converged`` needs the last round's convergence too (``converge_last``): at a cap of 6 iterations this
    capture's first round converges (so without ``converge_last`` the solve counts as converged) and its last
    round does not."""
    data, J, _, u0 = fk_dominated
    capped = refine_with_fk_errors(data, u0, K1K2, False, motion_jacobians=J, max_iterations=6)
    assert not capped.converged and any("`max_iterations` = 6" in w for w in capped.refined.warnings)
    two_steps = refine_with_fk_errors(data, u0, K1K2, False, motion_jacobians=J, max_iterations=6, converge_last=False)
    assert two_steps.converged and two_steps.refined.warnings == ()
    assert capped.iterations > two_steps.iterations  # the last round ran to its cap of 6, not 2 steps


def test_fk_solve_needs_an_em_round() -> None:
    s, obs, Th = synth.fk_noisy_scene(0, 12)
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in Th])
    init = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    with pytest.raises(ValueError, match="em_rounds >= 1, got 0"):
        refine_with_fk_errors(data, init, em_rounds=0)


def test_fk_model_reports_its_own_residual_and_the_rigid_chains():
    """The FK-error model's in-sample residual applies each frame's deviation; the chain figure does not."""
    s, obs, Th = synth.fk_noisy_scene(3, 12)
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in Th])
    init = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    fk = refine_with_fk_errors(data, init)
    # 0.5 mm FK errors cost the rigid chain pixels; the deviations take most of them back towards the noise
    assert fk.corrected_rms_px < 0.8 * fk.refined.rms_px
    assert fk.corrected_rms_px > 0.05  # not below the corner noise (0.1 px) by much: the deviations are shrunk
    n = np.bincount(data.frame_index)
    pooled = np.sqrt(np.sum(n * fk.corrected_frame_rms_px**2) / n.sum())
    assert fk.corrected_rms_px == pytest.approx(pooled, rel=1e-9)
    assert fk.corrected_frame_rms_px.shape == (12,)


@pytest.mark.slow
def test_solve_outcome_and_calibration_json_state_both_residuals():
    from exocal.handeye.result import build_result

    _, obs, Th = synth.fk_noisy_scene(4, 16)
    fk = solve_chain(obs, Th, synth.SIZE, SolveOptions(model_fk_errors=True))
    rigid = solve_chain(obs, Th, synth.SIZE, SolveOptions(model_fk_errors=False))
    assert fk.fk_corrected_rms_px is not None and fk.rms_px == fk.fk_corrected_rms_px < fk.chain_rms_px
    assert fk.chain_rms_px == fk.refined.rms_px  # the rigid-chain prediction with the FK model's globals
    assert rigid.fk_corrected_rms_px is None and rigid.rms_px == rigid.chain_rms_px
    names = [f"{i}.png" for i in range(16)]
    board = next(o for o in obs if o is not None).board
    cal = build_result(fk, board, names, synth.SIZE, None)
    assert cal.rms_reprojection_px == pytest.approx(fk.rms_px) and cal.rms_chain_px == pytest.approx(fk.chain_rms_px)
    used = [f for f in cal.frames if f.used]
    assert all(f.rms_px is not None and f.chain_rms_px is not None and f.rms_px < f.chain_rms_px + 1e-9 for f in used)
    cal_r = build_result(rigid, board, names, synth.SIZE, None)
    assert cal_r.rms_reprojection_px == cal_r.rms_chain_px
    assert all(f.rms_px == f.chain_rms_px for f in cal_r.frames)


def test_f_quantile_matches_scipys_for_the_dofs_the_selection_meets():
    from scipy import special

    from exocal.handeye.fk_errors import f_quantile

    for d1, d2 in ((36, 30), (36, 600), (84, 4000), (114, 2400), (588, 60000), (600, 30)):
        exact = special.fdtri(d1, d2, 0.999)
        assert f_quantile(d1, d2, 0.999) == pytest.approx(exact, rel=0.007), (d1, d2)
