"""solve.solve_chain on synthetic observations with known truth: accuracy, outliers, pairing, scale, options."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import synth

from exocal.errors import SolveError
from exocal.estimation.uncertainty import pose_tangent
from exocal.geometry import se3
from exocal.handeye.pipeline import SolveOptions, SolveOutcome, solve_chain
from exocal.vision.detect import BoardObservation

NOISE_PX = 0.15
N_FRAMES = 20
# eye-to-hand: camera 1.2 m from a 14 cm board; the solver's own 1-sigma here is ~0.45 mm / 0.08 deg
E2H_POS_TOL_MM, E2H_ROT_TOL_DEG = 1.0, 0.15
# eye-in-hand: camera 0.45 m from the board; 1-sigma ~0.05 mm / 0.02 deg
EIH_POS_TOL_MM, EIH_ROT_TOL_DEG = 0.5, 0.05
# K known (fixed intrinsics), both modes: 1-sigma <= 0.08 mm / 0.004 deg
FIXED_K_POS_TOL_MM, FIXED_K_ROT_TOL_DEG = 0.5, 0.05
BOARD_POS_TOL_MM = 1.0
FX_REL_TOL = 1e-3  # 0.1 %
CHI2_6DOF_MAX = 22.5  # p = 0.001: the error agrees with the reported covariance
SCALE_TOL = 0.002  # estimated print scale within 0.2 %
TOL = {"eye_to_hand": (E2H_POS_TOL_MM, E2H_ROT_TOL_DEG), "eye_in_hand": (EIH_POS_TOL_MM, EIH_ROT_TOL_DEG)}


def _solve(scene: synth.Scene, seed: int = 0, noise: float = NOISE_PX, **kw: object) -> SolveOutcome:
    obs = synth.observations(scene, np.random.default_rng(seed), noise)
    return solve_chain(obs, scene.T_hand_in_world, synth.SIZE, SolveOptions(mode=scene.mode, **kw))  # type: ignore[arg-type]


@pytest.fixture(scope="module", params=["eye_to_hand", "eye_in_hand"])
def scene(request: pytest.FixtureRequest) -> synth.Scene:
    return synth.make_scene(np.random.default_rng(0), N_FRAMES, request.param)


@pytest.fixture(scope="module")
def solved(scene: synth.Scene) -> SolveOutcome:
    return _solve(scene)


@pytest.mark.slow
def test_recovers_camera_and_board(scene: synth.Scene, solved: SolveOutcome) -> None:
    pos_tol, rot_tol = TOL[scene.mode]
    pos, rot = se3.pose_error(solved.T_cam_in_mount, scene.T_cam_in_mount)
    assert pos < pos_tol and rot < rot_tol, f"{scene.mode}: camera {pos:.3f} mm / {rot:.4f} deg"
    assert se3.pose_error(solved.T_board_in_mount, scene.T_board_in_mount)[0] < BOARD_POS_TOL_MM
    assert abs(solved.K[0, 0] / scene.K[0, 0] - 1) < FX_REL_TOL
    assert abs(solved.K[1, 1] / scene.K[1, 1] - 1) < FX_REL_TOL
    assert abs(solved.rms_px - NOISE_PX * np.sqrt(2)) < 0.3 * NOISE_PX  # 2-D residual RMS of 0.15 px per axis
    e = pose_tangent(solved.T_cam_in_mount, scene.T_cam_in_mount)
    assert e @ np.linalg.solve(solved.refined.cov_cam_in_mount, e) < CHI2_6DOF_MAX
    assert solved.used == list(range(N_FRAMES))
    assert all(f.used and f.reject_reason is None and f.rms_px is not None for f in solved.frames)
    assert abs(solved.board_scale - 1) < SCALE_TOL
    assert (solved.board_scale_sigma is not None) == solved.model.free_scale
    assert solved.model is not None and solved.model.intrinsics in ("k1k2", "full")  # chosen by held-out RMS
    names = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    assert set(solved.intrinsics_sigma) == set(names[: 6 if solved.model.intrinsics == "k1k2" else 9])
    assert solved.intrinsics_rms_px is not None


@pytest.mark.slow
def test_outlier_frame_is_rejected(scene: synth.Scene) -> None:
    bad = 5
    Th = list(scene.T_hand_in_world)
    Th[bad] = Th[12]  # image 5 paired with the robot pose of frame 12
    out = _solve(dataclasses.replace(scene, T_hand_in_world=Th))
    f = out.frames[bad]
    assert not f.used and f.reject_reason is not None and f.reject_reason.startswith("outlier")
    assert "wrong robot pose" in f.reject_reason
    assert bad not in out.used and len(out.used) == N_FRAMES - 1
    pos_tol, rot_tol = TOL[scene.mode]
    pos, rot = se3.pose_error(out.T_cam_in_mount, scene.T_cam_in_mount)
    assert pos < pos_tol and rot < rot_tol


@pytest.mark.slow
def test_off_by_one_run_is_named(scene: synth.Scene) -> None:
    k = 6
    Th = list(scene.T_hand_in_world)
    for i in range(k, k + 4):
        Th[i] = scene.T_hand_in_world[i - 1]  # images k..k+3 paired with the previous frame's joint state
    out = _solve(dataclasses.replace(scene, T_hand_in_world=Th))
    rejected = [f.index for f in out.frames if f.reject_reason and f.reject_reason.startswith("outlier")]
    assert rejected == list(range(k, k + 4))
    msg = [w for w in out.warnings if "consecutive outliers" in w]
    assert len(msg) == 1
    assert f"frames {k}..{k + 3}" in msg[0] and "off-by-one" in msg[0]
    pos_tol, rot_tol = TOL[scene.mode]
    pos, rot = se3.pose_error(out.T_cam_in_mount, scene.T_cam_in_mount)
    assert pos < pos_tol and rot < rot_tol


def _views_about_one_axis(rng: np.random.Generator, wobble_deg: float, n: int = 12) -> list[np.ndarray]:
    """Board views at ~1 m, turned -60..60 deg about the board normal (+ a small wobble about random axes)."""
    base = se3.make_T(se3.rpy_to_R([np.pi + 0.3, 0.2, 0.0]), [0.0, 0.0, 1.0])
    out = []
    for a in np.linspace(-60, 60, n):
        R = se3.rpy_to_R([0, 0, np.radians(a)]) @ se3.rotvec_to_R(rng.normal(0, np.radians(wobble_deg), 3))
        out.append(base @ se3.make_T(R, rng.uniform([-0.1, -0.08, -0.1], [0.1, 0.08, 0.1])))
    return out


@pytest.mark.slow
def test_rotations_about_one_axis_refused() -> None:
    rng = np.random.default_rng(1)
    sc = synth.scene_from_board_poses(_views_about_one_axis(rng, 0.0))
    with pytest.raises(SolveError, match=r"singular.*degenerate robot motion"):
        _solve(sc)


def test_a_singular_solve_of_few_poses_blames_their_number() -> None:
    """With fewer than chain.FEW_POSES poses a singular solve asks for more poses, not for other rotations."""
    from exocal.handeye.chain import FEW_POSES

    rng = np.random.default_rng(1)
    sc = synth.scene_from_board_poses(_views_about_one_axis(rng, 0.0, n=FEW_POSES - 1))
    with pytest.raises(SolveError, match=rf"singular: its {FEW_POSES - 1} poses .*too few.*add poses: {FEW_POSES}"):
        _solve(sc)


@pytest.mark.slow
def test_nearly_parallel_axes_warned() -> None:
    rng = np.random.default_rng(2)
    sc = synth.scene_from_board_poses(_views_about_one_axis(rng, 2.0))
    out = _solve(sc)
    assert any("degenerate motion" in w and "nearly parallel" in w for w in out.warnings), out.warnings


@pytest.mark.slow
def test_tiny_rotation_warned() -> None:
    rng = np.random.default_rng(3)
    base = se3.make_T(se3.rpy_to_R([np.pi + 0.3, 0.2, 0.0]), [0.0, 0.0, 1.0])
    views = [
        base @ se3.make_T(se3.rotvec_to_R(rng.normal(0, np.radians(2), 3)), rng.uniform(-0.08, 0.08, 3))
        for _ in range(12)
    ]
    out = _solve(synth.scene_from_board_poses(views))
    w = [m for m in out.warnings if "rotates only" in m]
    assert len(w) == 1 and "add poses with larger wrist rotations" in w[0]
    assert out.sigma_cam_in_mount.pos_mm > 0.5  # and the reported uncertainty says so
    assert any("large uncertainty of the camera pose" in m for m in out.warnings)


@pytest.fixture(scope="module")
def scale_scenes() -> tuple[synth.Scene, synth.Scene]:
    """The same views of a correct print and of one printed at 97 % (eye-to-hand)."""
    good = synth.make_scene(np.random.default_rng(4), N_FRAMES, "eye_to_hand")
    return good, dataclasses.replace(good, scale=0.97)


@pytest.mark.slow
def test_board_printed_at_97_percent(scale_scenes: tuple[synth.Scene, synth.Scene]) -> None:
    good, small = scale_scenes
    ref, out = _solve(good), _solve(small)
    assert abs(out.board_scale - 0.97) < SCALE_TOL
    assert out.board_scale_sigma is not None and out.board_scale_sigma < SCALE_TOL
    w = [m for m in out.warnings if "printed at" in m]
    assert len(w) == 1 and "printed at 97.00 %" in w[0] and f"{good.board.marker_length_m * 1000:.2f} mm" in w[0]
    assert not any("printed at" in m for m in ref.warnings)
    err_ref, err = (
        se3.pose_error(ref.T_cam_in_mount, good.T_cam_in_mount)[0],
        se3.pose_error(out.T_cam_in_mount, small.T_cam_in_mount)[0],
    )
    assert err < 2 * err_ref + 0.05, f"97 % print: {err:.3f} mm vs correct print {err_ref:.3f} mm"


@pytest.mark.slow
def test_fixed_board_scale_and_assume_exact(scale_scenes: tuple[synth.Scene, synth.Scene]) -> None:
    good, small = scale_scenes
    fixed = _solve(small, board_scale=0.97)
    assert fixed.board_scale == 0.97 and fixed.board_scale_sigma is None
    assert "board_scale" not in fixed.refined.param_names
    assert se3.pose_error(fixed.T_cam_in_mount, small.T_cam_in_mount)[0] < E2H_POS_TOL_MM
    assert not any("printed at" in m for m in fixed.warnings)
    exact = _solve(good, assume_exact_board=True)
    assert exact.board_scale == 1.0 and exact.board_scale_sigma is None
    assert se3.pose_error(exact.T_cam_in_mount, good.T_cam_in_mount)[0] < E2H_POS_TOL_MM
    # assuming an exact board that is really 3 % small: the camera error grows far beyond the tolerance
    wrong = _solve(small, assume_exact_board=True)
    assert wrong.board_scale == 1.0
    assert se3.pose_error(wrong.T_cam_in_mount, small.T_cam_in_mount)[0] > 3 * E2H_POS_TOL_MM


@pytest.mark.slow
def test_fixed_intrinsics_from_K_hint(scene: synth.Scene) -> None:
    out = _solve(scene, K_hint=scene.K)
    np.testing.assert_array_equal(out.K, scene.K)
    np.testing.assert_array_equal(out.dist, np.zeros(5))
    assert out.intrinsics_sigma == {} and out.intrinsics_rms_px is None
    assert not any(n in out.refined.param_names for n in ("fx", "k1"))
    pos, rot = se3.pose_error(out.T_cam_in_mount, scene.T_cam_in_mount)
    assert pos < FIXED_K_POS_TOL_MM and rot < FIXED_K_ROT_TOL_DEG, f"{scene.mode}: {pos:.3f} mm / {rot:.4f} deg"
    # the hint is only a starting point when refinement is asked for
    K_off = scene.K * np.array([[1.01, 1, 1], [1, 1.01, 1], [1, 1, 1]])
    refined = _solve(scene, K_hint=K_off, fix_intrinsics=False)
    assert abs(refined.K[0, 0] / scene.K[0, 0] - 1) < FX_REL_TOL


def test_fix_intrinsics_without_K_is_refused(scene: synth.Scene) -> None:
    with pytest.raises(SolveError, match="`fix_intrinsics` needs K"):
        _solve(scene, fix_intrinsics=True)


def test_too_few_poses(scene: synth.Scene) -> None:
    obs = synth.observations(scene, np.random.default_rng(0), NOISE_PX)[:2]
    with pytest.raises(SolveError, match=r"too few usable poses: 2 of 2 frames .* \(need >= 3\)"):
        solve_chain(obs, scene.T_hand_in_world[:2], synth.SIZE, SolveOptions(mode=scene.mode))


def _truncated(o: BoardObservation, n: int) -> BoardObservation:
    """The observation keeping only its first n corners (n / 4 markers)."""
    return dataclasses.replace(
        o, ids=o.ids[: n // 4], object_points_m=o.object_points_m[:n], image_points_px=o.image_points_px[:n]
    )


def test_frames_with_too_few_corners(scene: synth.Scene) -> None:
    obs = synth.observations(scene, np.random.default_rng(0), NOISE_PX)[:8]
    few: list[BoardObservation | None] = [
        o if i < 2 or o is None else _truncated(o, 4) for i, o in enumerate(obs)
    ]  # only frames 0 and 1 keep >= 8 corners
    with pytest.raises(SolveError, match="too few usable poses: 2 of 8 frames show the board with >= 8 corners"):
        solve_chain(few, scene.T_hand_in_world[:8], synth.SIZE, SolveOptions(mode=scene.mode))


@pytest.mark.slow
def test_frame_reject_reasons(scene: synth.Scene) -> None:
    obs = synth.observations(scene, np.random.default_rng(0), NOISE_PX)
    obs[1] = None
    obs[2] = _truncated(obs[2], 4)  # type: ignore[arg-type]
    opts = SolveOptions(mode=scene.mode, use_frames=[i for i in range(N_FRAMES) if i != 3])
    out = solve_chain(obs, scene.T_hand_in_world, synth.SIZE, opts)
    assert out.frames[1].reject_reason == "board not detected" and out.frames[1].n_corners == 0
    assert out.frames[2].reject_reason == "only 4 corners (need >= 8)"
    assert out.frames[3].reject_reason == "excluded by `use_frames`"
    assert out.used == [i for i in range(N_FRAMES) if i not in (1, 2, 3)]
    assert se3.pose_error(out.T_cam_in_mount, scene.T_cam_in_mount)[0] < TOL[scene.mode][0]


def test_outcome_reports_convergence_and_a_capped_solve(scene: synth.Scene, solved: SolveOutcome) -> None:
    assert solved.converged and solved.iterations >= 1
    assert solved.final_cost_per_obs <= solved.initial_cost_per_obs
    assert not any("iteration cap" in w for w in solved.warnings)
    capped = _solve(scene, max_iterations=1, model_fk_errors=False)
    assert not capped.converged and capped.iterations == 1
    assert any("iteration cap (`max_iterations` = 1)" in w for w in capped.warnings)
