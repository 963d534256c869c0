"""calibration: calibration.json from a solve (SPEC section 5 names), sim errors, prediction through the chain."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import synth

from exocal import boards
from exocal.geometry import se3
from exocal.handeye import result as calibration
from exocal.handeye.pipeline import SolveOptions, SolveOutcome, solve_chain
from exocal.schema import CalibrationResult, GroundTruth
from exocal.vision import pnp

N = 10
NOISE_PX = 0.15
PREDICT_TOL_PX = 1e-9  # same projection, two code paths
FIELDS = {
    "eye_to_hand": (("T_cam_world", "T_hand_board"), ("T_cam_hand", "T_world_board")),
    "eye_in_hand": (("T_cam_hand", "T_world_board"), ("T_cam_world", "T_hand_board")),
}


@pytest.fixture(scope="module", params=["eye_to_hand", "eye_in_hand"])
def case(request: pytest.FixtureRequest) -> tuple[synth.Scene, SolveOutcome, GroundTruth]:
    sc = synth.make_scene(np.random.default_rng(7), N, request.param)
    obs = synth.observations(sc, np.random.default_rng(8), NOISE_PX)
    obs[3] = None  # one frame without the board
    out = solve_chain(obs, sc.T_hand_in_world, synth.SIZE, SolveOptions(mode=sc.mode))
    e2h = sc.mode == "eye_to_hand"
    gt = GroundTruth(
        mode=sc.mode,  # type: ignore[arg-type]
        T_cam_in_world=sc.T_cam_in_mount.tolist() if e2h else None,
        T_board_in_hand=sc.T_board_in_mount.tolist() if e2h else None,
        T_cam_in_hand=None if e2h else sc.T_cam_in_mount.tolist(),
        T_board_in_world=None if e2h else sc.T_board_in_mount.tolist(),
        K=sc.K.tolist(),
        dist=sc.dist.tolist(),
    )
    return sc, out, gt


def _build(sc: synth.Scene, out: SolveOutcome, gt: GroundTruth | None) -> CalibrationResult:
    names = [f"frames/{i:03d}.png" for i in range(N)]
    return calibration.build_result(out, sc.board, names, synth.SIZE, "2026-12-12T10:00:00Z", gt)


def test_spec_field_names(case: tuple[synth.Scene, SolveOutcome, GroundTruth]) -> None:
    sc, out, gt = case
    cal = _build(sc, out, gt)
    (a, c), (absent_a, absent_c) = FIELDS[sc.mode]
    np.testing.assert_array_equal(np.asarray(getattr(cal, a)), out.T_cam_in_mount)
    np.testing.assert_array_equal(np.asarray(getattr(cal, c)), out.T_board_in_mount)
    assert getattr(cal, absent_a) is None and getattr(cal, absent_c) is None
    assert set(cal.uncertainty) == {a, c}
    assert cal.uncertainty[a].pos_mm == pytest.approx(out.sigma_cam_in_mount.pos_mm)
    assert cal.uncertainty[c].rot_deg == pytest.approx(out.sigma_board_in_mount.rot_deg)
    assert cal.mode == sc.mode and cal.n_poses_used == N - 1 == len(out.used)
    assert cal.rms_reprojection_px == out.rms_px
    assert cal.image_size == synth.SIZE and cal.captured_at == "2026-12-12T10:00:00Z"
    assert cal.board == sc.board and cal.board_scale == out.board_scale
    assert cal.frames[3].image == "frames/003.png" and not cal.frames[3].used
    assert cal.frames[3].reject_reason == "board not detected"
    assert cal.frames[0].used and cal.frames[0].n_corners == 64 and cal.frames[0].rms_px is not None
    assert cal.intrinsics_sigma_px is not None and "fx" in cal.intrinsics_sigma_px
    # the JSON round trip is lossless and validates
    again = CalibrationResult.model_validate_json(cal.model_dump_json())
    assert again == cal


def test_sim_errors_from_ground_truth(case: tuple[synth.Scene, SolveOutcome, GroundTruth]) -> None:
    sc, out, gt = case
    cal = _build(sc, out, gt)
    (cam, board), (absent_cam, absent_board) = FIELDS[sc.mode]
    pos, rot = se3.pose_error(out.T_cam_in_mount, sc.T_cam_in_mount)
    board_pos = se3.pose_error(out.T_board_in_mount, sc.T_board_in_mount)[0]
    assert getattr(cal, f"{cam}_pos_err_mm") == pytest.approx(pos, abs=1e-12)
    assert getattr(cal, f"{cam}_rot_err_deg") == pytest.approx(rot, abs=1e-12)
    assert getattr(cal, f"{board}_pos_err_mm") == pytest.approx(board_pos, abs=1e-12)
    # the other mode's error fields stay empty
    assert getattr(cal, f"{absent_cam}_pos_err_mm") is None and getattr(cal, f"{absent_cam}_rot_err_deg") is None
    assert getattr(cal, f"{absent_board}_pos_err_mm") is None
    assert cal.fx_err_pct == pytest.approx((out.K[0, 0] - sc.K[0, 0]) / sc.K[0, 0] * 100, abs=1e-12)
    assert 0 < getattr(cal, f"{cam}_pos_err_mm") < 1.5 and abs(cal.fx_err_pct) < 0.1
    real = _build(sc, out, None)  # real data: no truth, no error fields
    assert getattr(real, f"{cam}_pos_err_mm") is None and getattr(real, f"{cam}_rot_err_deg") is None
    assert real.fx_err_pct is None


def test_eye_in_hand_errors_name_the_eye_in_hand_transforms() -> None:
    """The camera-in-hand error goes to T_cam_hand_*, the board-in-world error to T_world_board_*: a wrong
    camera in the hand shows in the camera field, not in the eye-to-hand T_cam_world field."""
    sc = synth.make_scene(np.random.default_rng(7), N, "eye_in_hand")
    obs = synth.observations(sc, np.random.default_rng(8), NOISE_PX)
    out = solve_chain(obs, sc.T_hand_in_world, synth.SIZE, SolveOptions(mode=sc.mode))
    shift = se3.make_T(np.eye(3), [0.002, 0.0, 0.0])  # 2 mm on the camera, 5 mm on the board
    bent = dataclasses.replace(
        out,
        T_cam_in_mount=sc.T_cam_in_mount @ shift,
        T_board_in_mount=se3.make_T(np.eye(3), [0.0, 0.005, 0.0]) @ sc.T_board_in_mount,
    )
    gt = GroundTruth(
        mode="eye_in_hand",
        T_cam_in_hand=sc.T_cam_in_mount.tolist(),
        T_board_in_world=sc.T_board_in_mount.tolist(),
        K=sc.K.tolist(),
        dist=sc.dist.tolist(),
    )
    cal = _build(sc, bent, gt)
    assert cal.T_cam_hand_pos_err_mm == pytest.approx(2.0, abs=1e-9)
    assert cal.T_cam_hand_rot_err_deg == pytest.approx(0.0, abs=1e-6)
    assert cal.T_world_board_pos_err_mm == pytest.approx(5.0, abs=1e-9)
    assert cal.T_cam_world_pos_err_mm is None and cal.T_cam_world_rot_err_deg is None
    assert cal.T_hand_board_pos_err_mm is None


def test_predict_pixels_is_projection_through_the_chain(case: tuple[synth.Scene, SolveOutcome, GroundTruth]) -> None:
    sc, out, gt = case
    cal = _build(sc, out, gt)
    A, C = calibration.poses_in_mounts(cal)
    X = boards.geometry(sc.board).all_corners
    for i in (0, 4, 9):
        Th = sc.T_hand_in_world[i]
        B = Th if sc.mode == "eye_to_hand" else se3.invert(Th)
        T = se3.invert(A) @ B @ C
        np.testing.assert_allclose(calibration.T_board_in_cam(cal, Th), T, atol=1e-12)
        ref = pnp.project(cal.board_scale * X, T, np.asarray(cal.K), np.asarray(cal.dist))
        pred = calibration.predict_pixels(cal, Th, X)
        assert np.abs(pred - ref).max() < PREDICT_TOL_PX
        truth = pnp.project(X, sc.T_board_in_cam[i], sc.K, sc.dist)
        assert np.sqrt(np.mean(np.sum((pred - truth) ** 2, 1))) < 0.5  # the solve predicts the true corners


def test_truth_calibration_predicts_exactly(case: tuple[synth.Scene, SolveOutcome, GroundTruth]) -> None:
    sc, out, gt = case
    exact = dataclasses.replace(
        out,
        T_cam_in_mount=sc.T_cam_in_mount,
        T_board_in_mount=sc.T_board_in_mount,
        K=sc.K,
        dist=sc.dist,
        board_scale=1.0,
    )
    cal = _build(sc, exact, gt)
    assert getattr(cal, f"{FIELDS[sc.mode][0][0]}_pos_err_mm") == 0.0
    X = boards.geometry(sc.board).all_corners
    for i in range(N):
        truth = pnp.project(X, sc.T_board_in_cam[i], sc.K, sc.dist)
        assert np.abs(calibration.predict_pixels(cal, sc.T_hand_in_world[i], X) - truth).max() < 1e-6
