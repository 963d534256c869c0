"""refine: analytic chain Jacobian vs finite differences, right Jacobian of SO(3), convergence, covariance."""

from __future__ import annotations

import functools

import numpy as np
import pytest
import synth

from exocal import boards
from exocal.errors import SolveError
from exocal.estimation.uncertainty import numeric_jacobian, pose_tangent
from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector
from exocal.handeye import closed_form as handeye
from exocal.handeye.chain import ChainData, ChainModel, Unknowns, marker_squares, refine
from exocal.handeye.observations import chain_data
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

MODES = ("eye_to_hand", "eye_in_hand")
ALL_INTRINSICS = tuple(range(9))
DIST_TRUE = np.array([-0.08, 0.05, 0.0008, -0.0005, -0.01])
FD_EPS = 1e-7  # parameter units (rad, m, px, 1): the chain is smooth at this scale
FD_TOL = 2e-5  # |J - J_fd| relative to each column's largest entry
FD_ABS_TOL = 2e-4  # px per unit: rounding of ~1e3 px residuals over a 2e-7 step
RECOVER_POS_TOL_M = 1e-6  # noise-free data: the solve lands on the truth
RECOVER_ROT_TOL_DEG = 1e-5
RECOVER_REL_TOL = 1e-6  # fx, board scale
MC_SEEDS = 30
MC_NOISE_PX = 0.3
MC_RATIO = (0.7, 1.5)  # Monte-Carlo spread / predicted sigma


def _data(scene: synth.Scene, noise_px: float, rng: np.random.Generator) -> ChainData:
    obs = synth.observations(scene, rng, noise_px)
    return chain_data(obs, [handeye.chain_motion(T, scene.mode) for T in scene.T_hand_in_world])  # type: ignore[arg-type]


def _truth(scene: synth.Scene) -> Unknowns:
    return Unknowns(scene.T_cam_in_mount, scene.T_board_in_mount, intrinsics_vector(scene.K, scene.dist), scene.scale)


@pytest.fixture(scope="module", params=MODES)
def scene(request: pytest.FixtureRequest) -> synth.Scene:
    return synth.make_scene(np.random.default_rng(11), 6, request.param, scale=0.98, dist=DIST_TRUE)


def test_jacobian_matches_finite_differences_for_every_parameter(scene: synth.Scene) -> None:
    rng = np.random.default_rng(1)
    data = _data(scene, 0.2, rng)
    init = Unknowns(scene.T_cam_in_mount, scene.T_board_in_mount, intrinsics_vector(scene.K, DIST_TRUE), 1.0)
    model = ChainModel(data, init, ALL_INTRINSICS, free_scale=True)
    assert model.n_params == 12 + 9 + 1
    assert model.param_names[-1] == "board_scale" and "k3" in model.param_names
    x = model.x0()
    # a perturbed point: the Jacobian must be right away from the linearisation point too
    x[:12] += rng.normal(0, 0.01, 12)
    x[12:16] += rng.normal(0, 2.0, 4)
    x[16:21] += rng.normal(0, 0.003, 5)
    x[21] = 0.98
    J = model.jacobian(x)
    J_fd = numeric_jacobian(model.residuals, x, FD_EPS)
    assert J.shape == J_fd.shape == (2 * len(data.image_points_px), model.n_params)
    for k, name in enumerate(model.param_names):
        atol = FD_TOL * np.abs(J_fd[:, k]).max() + FD_ABS_TOL
        err = np.abs(J[:, k] - J_fd[:, k]).max()
        assert err < atol, f"{scene.mode} d/d {name}: max |J - J_fd| = {err:.3g} (tol {atol:.3g})"


def test_jacobian_with_fixed_intrinsics_and_scale(scene: synth.Scene) -> None:
    rng = np.random.default_rng(2)
    data = _data(scene, 0.0, rng)
    model = ChainModel(data, _truth(scene), (), free_scale=False)
    assert model.n_params == 12
    x = rng.normal(0, 0.01, 12)
    J_fd = numeric_jacobian(model.residuals, x, FD_EPS)
    np.testing.assert_allclose(model.jacobian(x), J_fd, rtol=0, atol=FD_TOL * np.abs(J_fd).max() + FD_ABS_TOL)


@pytest.mark.parametrize("mode", MODES)
def test_refine_recovers_truth_from_perturbed_init(mode: str) -> None:
    rng = np.random.default_rng(3)
    sc = synth.make_scene(rng, 8, mode, scale=0.97, dist=DIST_TRUE)
    data = _data(sc, 0.0, rng)
    dT = se3.make_T(se3.rotvec_to_R([0.03, -0.02, 0.02]), [0.01, -0.008, 0.012])
    intr0 = intrinsics_vector(sc.K, DIST_TRUE) + np.array([15, -12, 8, -6, 0.02, -0.01, 0.0005, 0.0005, 0.0])
    init = Unknowns(sc.T_cam_in_mount @ dT, sc.T_board_in_mount @ se3.invert(dT), intr0, 1.0)
    res = refine(data, init, ALL_INTRINSICS, free_scale=True)
    u = res.unknowns
    pos_A, rot_A = se3.pose_error(u.T_cam_in_mount, sc.T_cam_in_mount)
    pos_C, rot_C = se3.pose_error(u.T_board_in_mount, sc.T_board_in_mount)
    assert pos_A < RECOVER_POS_TOL_M * 1000 and pos_C < RECOVER_POS_TOL_M * 1000
    assert rot_A < RECOVER_ROT_TOL_DEG and rot_C < RECOVER_ROT_TOL_DEG
    assert abs(u.intrinsics[0] / sc.K[0, 0] - 1) < RECOVER_REL_TOL
    assert abs(u.board_scale / 0.97 - 1) < RECOVER_REL_TOL
    assert res.rms_px < 1e-6
    assert res.frame_rms_px.shape == (8,)
    assert res.cov_params.shape == (22, 22) and res.cov_cam_in_mount.shape == res.cov_board_in_mount.shape == (6, 6)


def test_refine_needs_three_frames() -> None:
    sc = synth.make_scene(np.random.default_rng(4), 4)
    obs = synth.observations(sc, np.random.default_rng(0), 0.0)
    data = chain_data([obs[0], obs[2]], [handeye.chain_motion(sc.T_hand_in_world[k], sc.mode) for k in (0, 2)])  # type: ignore[list-item]
    assert data.n_frames == 2
    with pytest.raises(SolveError, match=">= 3 usable poses, got 2"):
        refine(data, _truth(sc))


@pytest.mark.parametrize("mode", MODES)
def test_covariance_matches_monte_carlo(mode: str) -> None:
    sc = synth.make_scene(np.random.default_rng(6), 8, mode)
    truth = _truth(sc)
    free = (0, 1, 2, 3)
    errs_A, errs_C, covs_A, covs_C = [], [], [], []
    for seed in range(MC_SEEDS):
        data = _data(sc, MC_NOISE_PX, np.random.default_rng(1000 + seed))
        res = refine(data, truth, free, free_scale=True, static_corner_px=0.0)  # the random part: no static floor
        errs_A.append(pose_tangent(sc.T_cam_in_mount, res.unknowns.T_cam_in_mount))
        errs_C.append(pose_tangent(sc.T_board_in_mount, res.unknowns.T_board_in_mount))
        covs_A.append(res.cov_cam_in_mount)
        covs_C.append(res.cov_board_in_mount)
    for name, errs, covs in (("A", errs_A, covs_A), ("C", errs_C, covs_C)):
        e = np.array(errs)
        cov = np.mean(covs, axis=0)
        for part, sl in (("rotation", slice(0, 3)), ("position", slice(3, 6))):
            mc = np.sqrt(np.mean(np.sum(e[:, sl] ** 2, axis=1)))  # RMS error norm (the truth is the mean)
            pred = np.sqrt(np.trace(cov[sl, sl]))
            ratio = mc / pred
            assert MC_RATIO[0] < ratio < MC_RATIO[1], f"{mode} {name} {part}: Monte-Carlo / predicted = {ratio:.2f}"


def test_a_solve_stopped_at_its_iteration_cap_says_so() -> None:
    rng = np.random.default_rng(3)
    sc = synth.make_scene(rng, 8, "eye_to_hand")
    data = _data(sc, 0.1, rng)
    dT = se3.make_T(se3.rotvec_to_R([0.03, -0.02, 0.02]), [0.01, -0.008, 0.012])
    init = Unknowns(sc.T_cam_in_mount @ dT, sc.T_board_in_mount, intrinsics_vector(sc.K, sc.dist), 1.0)
    capped = refine(data, init, max_iterations=1)
    assert not capped.converged and capped.iterations == 1
    assert len(capped.warnings) == 1 and "`max_iterations` = 1" in capped.warnings[0]
    assert "--" not in capped.warnings[0]  # names the parameter, not a command-line flag
    assert capped.final_cost_per_obs < capped.initial_cost_per_obs
    full = refine(data, init)
    assert full.converged and full.warnings == () and 1 < full.iterations < 100
    assert full.initial_cost_per_obs == pytest.approx(capped.initial_cost_per_obs)
    # at the solution, 0.5 * |r|^2 per corner is half the squared RMS
    assert full.final_cost_per_obs == pytest.approx(0.5 * full.rms_px**2, rel=1e-9)


STATIC_BIAS_PX = 0.1  # injected marker-size bias [px]: every corner that far out of its marker, in every frame
# (the size of chain.STATIC_CORNER_PX; passed explicitly so the test does not move with that calibration)
STATIC_NOISE_PX = 0.05  # plus fresh noise in every frame
STATIC_FRAMES = (20, 80, 320)
STATIC_SEEDS = 6
STATIC_RATIO = (0.5, 2.0)  # RMS camera error / RMS reported sigma


def _static_bias_trials(
    n: int, floors_px: tuple[float | None, ...], free: tuple[int, ...] = (0, 1, 2, 3), bias_px: float = STATIC_BIAS_PX
) -> list[tuple[float, float]]:
    """Per floor (refine's ``static_corner_px``: [px], None estimated): (RMS camera position error, RMS reported
    sigma) [m], eye_to_hand, intrinsics ``free`` (default: K unknown), a static marker-size bias of ``bias_px``
    injected. Each seed's scene and observations are drawn once and solved with every floor."""
    out = []
    for floor_px in floors_px:
        trials = [_static_bias_trial(seed, n, bias_px, free, floor_px) for seed in range(STATIC_SEEDS)]
        out.append((_rms([e for e, _ in trials]), _rms([s for _, s in trials])))
    return out


@functools.cache
def _static_bias_trial(
    seed: int, n: int, bias_px: float, free: tuple[int, ...], floor_px: float | None
) -> tuple[float, float]:
    """(camera position error, reported sigma) [m] of one seed's solve; the same solve is shared by the tests
    that ask for it (e.g. 320 frames without the floor, K unknown), as it is deterministic."""
    sc, data = _static_bias_data(seed, n, bias_px)
    res = refine(data, _truth(sc), free, static_corner_px=floor_px)
    err = float(np.linalg.norm(res.unknowns.T_cam_in_mount[:3, 3] - sc.T_cam_in_mount[:3, 3]))
    return err, float(np.sqrt(np.trace(res.cov_cam_in_mount[3:, 3:])))


@functools.cache
def _static_bias_data(seed: int, n: int, bias_px: float) -> tuple[synth.Scene, ChainData]:
    """Seed ``seed``'s scene of ``n`` frames and its observations with the static bias (drawn once per session)."""
    rng = np.random.default_rng(500 + seed)
    sc = synth.make_scene(rng, n)
    X = boards.geometry(sc.board).all_corners
    out = (X.reshape(-1, 4, 3) - X.reshape(-1, 4, 3).mean(axis=1, keepdims=True)).reshape(-1, 3)
    grow = out / np.linalg.norm(out, axis=1, keepdims=True) * bias_px * rng.choice([-1, 1])
    obs = [
        BoardObservation(
            sc.board,
            np.array(sc.board.ids),
            X,
            pnp.project(X + grow * T[2, 3] / sc.K[0, 0], T, sc.K, sc.dist)
            + rng.normal(0, STATIC_NOISE_PX, (len(X), 2)),
        )
        for T in sc.T_board_in_cam
    ]
    return sc, chain_data(obs, [handeye.chain_motion(T, sc.mode) for T in sc.T_hand_in_world])


def _rms(v: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


@pytest.mark.slow
def test_a_static_marker_bias_keeps_the_sigma_from_shrinking_with_frames() -> None:
    """A corner bias the same in every frame does not average away: the error stops falling as frames
    grow, and so must the sigma (the static floor), keeping err/sigma in range; without the floor it does not."""
    rows = {n: _static_bias_trials(n, (STATIC_BIAS_PX,))[0] for n in STATIC_FRAMES[:-1]}
    # the most frames with and without the floor: the same scenes and observations (one draw per seed)
    rows[STATIC_FRAMES[-1]], (err, sig) = _static_bias_trials(STATIC_FRAMES[-1], (STATIC_BIAS_PX, 0.0))
    for n, (e, s) in rows.items():
        assert STATIC_RATIO[0] < e / s < STATIC_RATIO[1], f"{n} frames: err/sigma = {e / s:.2f}"
    assert rows[320][1] > 0.5 * rows[80][1]  # the floor: not the 1/2 of sqrt(80 / 320)
    # the test has teeth: without the floor the sigma is over-confident
    assert err / sig > 1.5 and rows[320][1] > 1.5 * sig, f"without the floor: err/sigma = {err / sig:.2f}"


def test_the_static_floor_needs_marker_squares() -> None:
    X = boards.geometry(boards.load_board("even-larger-4x4")).all_corners
    assert marker_squares(X)
    assert not marker_squares(X[:-1]) and not marker_squares(X[[1, 0, 2, 3]])  # not 4 each, not in order
    row = np.array([[0.01 * k, 0.0, 0.0] for k in range(8)])  # chessboard corners along a row
    assert not marker_squares(row) and not marker_squares(np.zeros((0, 3)))


@pytest.mark.slow
@pytest.mark.parametrize("free", [(0, 1, 2, 3), ()], ids=["K unknown", "K given"])
def test_the_estimated_floor_covers_an_injected_marker_bias(free: tuple[int, ...]) -> None:
    """The default floor sizes the static marker-size bias from the residuals: err/sigma stays in range
    from 20 to 320 frames, with K unknown (where the bias turns into camera distance) and K given."""
    ((e20, s20),) = _static_bias_trials(20, (None,), free)
    (e320, s320), (err, sig) = _static_bias_trials(320, (None, 0.0), free)  # the same scenes with and without
    for n, e, s in ((20, e20, s20), (320, e320, s320)):  # measured: 0.76 / 1.06 (K unknown), 0.90 / 1.01 (K given)
        assert STATIC_RATIO[0] < e / s < STATIC_RATIO[1], f"{n} frames: err/sigma = {e / s:.2f}"
    assert err / sig > 1.5, f"without the floor: err/sigma = {err / sig:.2f}"  # teeth: 2.06 (K unknown), 10.3


FLOOR_WITHOUT_BIAS = 1.6  # largest sigma with the estimated floor / sigma without it, on unbiased data


@pytest.mark.parametrize("free", [(0, 1, 2, 3), ()], ids=["K unknown", "K given"])
def test_the_estimated_floor_stays_modest_without_a_bias(free: tuple[int, ...]) -> None:
    """Without a static bias the estimated sizes are noise (theta^2 + V ~ 2 V, shrinking with frames):
    the floor widens the sigma a little, it does not swamp it; cov_params_static is the part it adds."""
    sc = synth.make_scene(np.random.default_rng(7), 12)
    obs = synth.observations(sc, np.random.default_rng(8), noise_px=0.05)
    data = chain_data(obs, [handeye.chain_motion(T, sc.mode) for T in sc.T_hand_in_world])
    none, est = (refine(data, _truth(sc), free, static_corner_px=px) for px in (0.0, None))
    s0, s1 = (np.sqrt(np.trace(r.cov_cam_in_mount[3:, 3:])) for r in (none, est))
    assert s0 <= s1 <= FLOOR_WITHOUT_BIAS * s0, (s0, s1)
    assert est.cov_params_static is not None and none.cov_params_static is not None
    np.testing.assert_allclose(est.cov_params - est.cov_params_static, none.cov_params, rtol=1e-9, atol=1e-18)
    np.testing.assert_array_equal(none.cov_params_static, 0.0)
