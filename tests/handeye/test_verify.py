"""verify: held-out frames through the calibrated chain; moved / turned cameras fail with the error size."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import synth

from exocal import boards
from exocal.baseboard.station import StationError
from exocal.baseboard.verify import base_board_calibration
from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.handeye import result as calibration
from exocal.handeye import verify
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.schema import CalibrationResult
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
N_FIT, N_HELD = 14, 6
NOISE_PX = 0.15
MAX_RMS, MAX_MM = verify.DEFAULT_MAX_RMS_PX, verify.DEFAULT_MAX_ERR_MM
SHIFT_M = 0.005
TURN_DEG = 0.5
SPLIT_TOL_MM = 0.01  # along/across split of an exact, noise-free shift


@pytest.fixture(scope="module")
def setup() -> tuple[synth.Scene, CalibrationResult, list[BoardObservation | None]]:
    sc = synth.make_scene(np.random.default_rng(41), N_FIT + N_HELD, "eye_to_hand")
    obs = synth.observations(sc, np.random.default_rng(42), NOISE_PX)
    out = solve_chain(obs[:N_FIT], sc.T_hand_in_world[:N_FIT], synth.SIZE, SolveOptions())
    names = [f"frames/{i:03d}.png" for i in range(N_FIT)]
    cal = calibration.build_result(out, sc.board, names, synth.SIZE, None)
    return sc, cal, obs[N_FIT:]


def _check(cal: CalibrationResult, sc: synth.Scene, obs: list[BoardObservation | None]) -> list[verify.FrameCheck]:
    return [
        verify.check_frame(cal, f"held/{k}.png", o, sc.T_hand_in_world[N_FIT + k], MAX_RMS, MAX_MM)
        for k, o in enumerate(obs)
    ]


def _moved(cal: CalibrationResult, T_delta_in_world: np.ndarray) -> CalibrationResult:
    return cal.model_copy(update={"T_cam_world": (T_delta_in_world @ np.asarray(cal.T_cam_world)).tolist()})


@pytest.mark.slow
def test_correct_calibration_passes(setup: tuple) -> None:
    sc, cal, held = setup
    checks = _check(cal, sc, held)
    assert all(c.frame.passed and c.frame.reason is None for c in checks), [c.frame for c in checks]
    rms, med, mx, n_failed = verify.summarize(checks)
    assert n_failed == 0
    assert rms is not None and rms < 2 * NOISE_PX * np.sqrt(2)
    assert med is not None and mx is not None and mx < 1.0  # [mm]
    for c in checks:
        assert c.frame.n_corners == 64 and c.predicted_px is not None and c.predicted_px.shape == (64, 2)


def test_camera_moved_5_mm_fails_with_the_error_size(setup: tuple) -> None:
    sc, cal, held = setup
    d = np.array([1.0, -1.0, 0.5]) / np.linalg.norm([1.0, -1.0, 0.5]) * SHIFT_M
    checks = _check(_moved(cal, se3.make_T(np.eye(3), d)), sc, held)
    assert all(not c.frame.passed for c in checks)
    _, med, _, n_failed = verify.summarize(checks)
    assert n_failed == N_HELD
    assert med is not None and abs(med - SHIFT_M * 1000) < 1.0  # the 3D error is the shift
    for c in checks:
        assert c.frame.err_mm is not None and abs(c.frame.err_mm - 5.0) < 1.0
        assert c.frame.reason is not None and f"3D error {c.frame.err_mm:.2f} mm > {MAX_MM:.2f} mm" in c.frame.reason


def test_camera_turned_half_a_degree_fails(setup: tuple) -> None:
    sc, cal, held = setup
    A = np.asarray(cal.T_cam_world)
    turn = se3.make_T(A[:3, :3] @ se3.rotvec_to_R([0, np.radians(TURN_DEG), 0]) @ A[:3, :3].T, np.zeros(3))
    T_delta = se3.make_T(np.eye(3), A[:3, 3]) @ turn @ se3.make_T(np.eye(3), -A[:3, 3])  # about the camera centre
    checks = _check(_moved(cal, T_delta), sc, held)
    assert all(not c.frame.passed for c in checks)
    rms, _, _, _ = verify.summarize(checks)
    # 0.5 deg at ~1.1 m moves the board ~10 mm sideways: ~12 px
    assert rms is not None and rms > 5 * MAX_RMS
    for c in checks:
        assert c.frame.rms_px is not None and f"RMS {c.frame.rms_px:.2f} px > {MAX_RMS:.2f} px" in (
            c.frame.reason or ""
        )
        assert c.frame.across_ray_mm is not None and c.frame.across_ray_mm > 5.0


def test_along_and_across_ray_split(setup: tuple) -> None:
    sc, cal, _ = setup
    X = boards.geometry(sc.board).all_corners
    truth = cal.model_copy(
        update={
            "T_cam_world": sc.T_cam_in_mount.tolist(),
            "T_hand_board": sc.T_board_in_mount.tolist(),
            "K": sc.K.tolist(),
            "dist": [0.0] * 5,
            "board_scale": 1.0,
        }
    )
    k = N_FIT
    T = sc.T_board_in_cam[k]
    obs = BoardObservation(
        sc.board, np.array(sc.board.ids), X, calibration.predict_pixels(truth, sc.T_hand_in_world[k], X)
    )
    ray = T[:3, 3] / np.linalg.norm(T[:3, 3])
    perp = np.cross(ray, [0.0, 1.0, 0.0])
    perp /= np.linalg.norm(perp)
    for direction, along, across in ((ray, -SHIFT_M * 1000, 0.0), (perp, 0.0, SHIFT_M * 1000)):
        # move the camera by SHIFT_M along `direction` (camera frame): the board is predicted SHIFT_M the other way
        d_world = sc.T_cam_in_mount[:3, :3] @ direction * SHIFT_M
        vf = verify.check_frame(
            _moved(truth, se3.make_T(np.eye(3), d_world)), "f", obs, sc.T_hand_in_world[k], 1e3, 1e3
        ).frame
        assert vf.along_ray_mm is not None and vf.across_ray_mm is not None
        assert abs(vf.along_ray_mm - along) < SPLIT_TOL_MM, vf
        assert abs(vf.across_ray_mm - across) < SPLIT_TOL_MM, vf
        assert vf.err_mm == pytest.approx(SHIFT_M * 1000, abs=SPLIT_TOL_MM)


def test_frame_without_board(setup: tuple) -> None:
    sc, cal, _ = setup
    vf = verify.check_frame(cal, "x.png", None, sc.T_hand_in_world[0], MAX_RMS, MAX_MM).frame
    assert not vf.passed and vf.reason == "board not detected" and vf.rms_px is None
    rms, med, mx, n_failed = verify.summarize([verify.FrameCheck(vf, None, None)])
    assert (rms, med, mx, n_failed) == (None, None, None, 1)


def test_mismatched_capture_is_refused(setup: tuple) -> None:
    _, cal, _ = setup
    verify.check_compatible(cal, synth.SIZE, cal.board, "eye_to_hand", "cap/capture.json")  # compatible
    with pytest.raises(ExocalError) as exc:
        verify.check_compatible(cal, (1280, 720), cal.board, "eye_to_hand", "cap/capture.json")
    assert (
        "cap/capture.json: camera.image_size [1280, 720] differs from the calibration's image_size [1920, 1080]"
        in str(exc.value)
    )
    other = boards.load_board("hand-4x2")
    with pytest.raises(ExocalError) as exc:
        verify.check_compatible(cal, synth.SIZE, other, "eye_to_hand", "cap/capture.json")
    msg = str(exc.value)
    assert "board 'hand-4x2' (ids 242..249) is not the calibrated board 'even-larger-4x4' (ids 226..241)" in msg
    resized = cal.board.model_copy(update={"marker_length_m": 0.02, "name": "custom"})
    with pytest.raises(ExocalError) as exc:
        verify.check_compatible(cal, synth.SIZE, resized, "eye_to_hand", "cap/capture.json")
    msg = str(exc.value)
    assert "cap/capture.json: board 'custom' differs from the calibrated board 'even-larger-4x4'" in msg
    assert "in marker_length_m" in msg
    assert f"(0.02 here, {cal.board.marker_length_m} calibrated)" in msg
    renamed = cal.board.model_copy(update={"name": "my-copy"})  # the same geometry under another name: fine
    verify.check_compatible(cal, synth.SIZE, renamed, "eye_to_hand", "cap/capture.json")
    with pytest.raises(ExocalError, match="mode 'eye_in_hand' but the calibration is 'eye_to_hand'"):
        verify.check_compatible(cal, synth.SIZE, cal.board, "eye_in_hand", "cap/capture.json")


def _eye_in_hand_cal(T_cam_in_hand: np.ndarray) -> CalibrationResult:
    spec = boards.load_board("even-larger-4x4")
    return CalibrationResult(
        exocal_version="test", mode="eye_in_hand", T_cam_hand=T_cam_in_hand.tolist(),
        T_world_board=np.eye(4).tolist(), K=synth.K_TRUE.tolist(), dist=[0.0] * 5, image_size=synth.SIZE,
        captured_at=None, n_poses_used=10, rms_reprojection_px=0.2, board=spec, board_scale=0.99,
        uncertainty={}, frames=[],
    )  # fmt: skip


@pytest.mark.parametrize("station_file", ["example", "mirrored"])
def test_wrist_verify_with_station(tmp_path: Path, station_file: str) -> None:
    if station_file == "example":
        path, xyz, rpy, mirror = EXAMPLES / "station_single.json", [0.17523, -0.0196, -0.0041], [0.0, 0.0, 0.0], False
    else:
        xyz, rpy, mirror = [0.2, 0.05, 0.01], [0.02, -0.03, 0.4], True
        path = tmp_path / "station.json"
        arm = {"name": "arm1", "side": "right", "board": "coarse-3x3-arm1", "mirror_x": mirror,
               "board_in_base": {"xyz_m": xyz, "rpy_rad": rpy}}  # fmt: skip
        path.write_text(json.dumps({"format": "exocal.station/1", "world": "arm1", "arms": [arm]}))
    T_board_in_base = se3.make_T(se3.rpy_to_R(rpy), [-xyz[0] if mirror else xyz[0], xyz[1], xyz[2]])
    T_cam_in_hand = se3.make_T(se3.rpy_to_R([0.05, -0.1, 1.5]), [0.06, 0.02, 0.04])
    cal = base_board_calibration(_eye_in_hand_cal(T_cam_in_hand), path, "arm1")
    assert cal.board.name == "coarse-3x3-arm1" and cal.board_scale == 1.0
    np.testing.assert_allclose(np.asarray(cal.T_world_board), T_board_in_base, atol=1e-12)
    spec = cal.board
    X = boards.geometry(spec).all_corners
    rng = np.random.default_rng(5)
    centre = T_board_in_base[:3, 3]
    for _ in range(4):
        T_cam_in_base = synth.look_at(centre + np.array([0.08, 0.03, 0.4]) + rng.uniform(-0.05, 0.05, 3), centre)
        T_hand = T_cam_in_base @ se3.invert(T_cam_in_hand)
        T_bc = se3.invert(T_cam_in_base) @ T_board_in_base
        uv = calibration.predict_pixels(cal, T_hand, X)
        np.testing.assert_allclose(uv, pnp.project(X, T_bc, synth.K_TRUE, np.zeros(5)), atol=1e-6)
        obs = BoardObservation(spec, np.array(spec.ids), X, uv + rng.normal(0, NOISE_PX, uv.shape))
        vf = verify.check_frame(cal, "w.png", obs, T_hand, MAX_RMS, MAX_MM).frame
        assert vf.passed and vf.err_mm is not None and vf.err_mm < 1.0
        # a hand-eye result 5 mm off is caught by the base board
        off = cal.model_copy(update={"T_cam_hand": (T_cam_in_hand @ se3.make_T(np.eye(3), [0.005, 0, 0])).tolist()})
        assert not verify.check_frame(off, "w.png", obs, T_hand, MAX_RMS, MAX_MM).frame.passed


def test_wrist_verify_refuses_bad_inputs() -> None:
    cal = _eye_in_hand_cal(np.eye(4))
    with pytest.raises(ExocalError, match="wrist verify needs an eye_in_hand calibration"):
        base_board_calibration(cal.model_copy(update={"mode": "eye_to_hand"}), EXAMPLES / "station_single.json", "arm1")
    with pytest.raises(StationError, match="unknown arm 'arm9'; this station has arms: arm1"):
        base_board_calibration(cal, EXAMPLES / "station_single.json", "arm9")


def _own_gate(cal: CalibrationResult, sc: synth.Scene, obs: list[BoardObservation | None]) -> list[verify.FrameCheck]:
    """Checks at the calibration's own default thresholds (what `exocal verify` uses without options)."""
    max_px, max_mm, basis, ref_m = verify.thresholds(cal, None, None)
    assert basis.startswith("from the calibration") and ref_m is not None
    return [
        verify.check_frame(cal, f"held/{k}.png", o, sc.T_hand_in_world[N_FIT + k], max_px, max_mm, ref_m)
        for k, o in enumerate(obs)
    ]


def test_the_calibrations_own_gate_passes_good_and_fails_moved_or_turned(setup: tuple) -> None:
    sc, cal, held = setup
    gate = cal.verify_thresholds
    assert gate is not None and gate.max_rms_px < MAX_RMS and gate.max_err_mm < MAX_MM  # tighter than the defaults
    assert all(c.frame.passed for c in _own_gate(cal, sc, held))
    d = np.array([1.0, -1.0, 0.5]) / np.linalg.norm([1.0, -1.0, 0.5]) * SHIFT_M
    assert not any(c.frame.passed for c in _own_gate(_moved(cal, se3.make_T(np.eye(3), d)), sc, held))
    c = np.asarray(cal.T_cam_world)[:3, 3]
    turn = se3.make_T(se3.rotvec_to_R(np.radians(TURN_DEG) * np.array([0.0, 0.0, 1.0])), [0, 0, 0])
    about_cam = se3.make_T(np.eye(3), c) @ turn @ se3.make_T(np.eye(3), -c)
    assert not any(c.frame.passed for c in _own_gate(_moved(cal, about_cam), sc, held))


def test_the_calibrations_own_gate_fails_held_out_frames_paired_with_the_wrong_pose(setup: tuple) -> None:
    """Held-out images each recorded with the next frame's robot pose (a buffered camera) fail the own gate."""
    sc, cal, held = setup
    max_px, max_mm, _, ref_m = verify.thresholds(cal, None, None)
    n = len(held)
    checks = [
        verify.check_frame(cal, f"held/{k}.png", o, sc.T_hand_in_world[N_FIT + (k + 1) % n], max_px, max_mm, ref_m)
        for k, o in enumerate(held)
    ]
    assert not any(c.frame.passed for c in checks), [c.frame for c in checks]


def test_explicit_thresholds_override_the_calibrations_gate(setup: tuple) -> None:
    _, cal, _ = setup
    px, mm, basis, ref_m = verify.thresholds(cal, 7.0, 9.0)
    assert (px, mm, ref_m) == (7.0, 9.0, None) and "given" in basis
    gate = cal.verify_thresholds
    assert gate is not None
    px, mm, basis, ref_m = verify.thresholds(cal, None, 9.0)  # the px limit stays the calibration's, said so
    assert (px, mm, ref_m) == (gate.max_rms_px, 9.0, None)
    assert basis.startswith("3D error given, the same at every distance; from the calibration:")
    assert "grows with the distance" not in basis  # the given mm limit is flat
    px, mm, basis, ref_m = verify.thresholds(cal, 7.0, None)
    assert (px, mm, ref_m) == (7.0, gate.max_err_mm, gate.reference_distance_m) and "grows with the distance" in basis
    px, mm, basis, _ = verify.thresholds(cal.model_copy(update={"verify_thresholds": None}), None, None)
    assert (px, mm) == (MAX_RMS, MAX_MM) and "fixed defaults" in basis


def test_verify_frames_builds_the_verify_result(setup: tuple) -> None:
    sc, cal, held = setup
    names = [f"held/{k}.png" for k in range(len(held))]
    Ts = sc.T_hand_in_world[N_FIT:]
    v = verify.verify_frames(cal, names, held, Ts, MAX_RMS, MAX_MM, "cal.json", "caps/held")
    rms, med, mx, n_failed = verify.summarize(_check(cal, sc, held))
    r = v.result
    assert r.passed and r.n_frames == len(held) and r.n_failed == n_failed == 0
    assert (r.rms_px, r.median_err_mm, r.max_frame_err_mm) == (rms, med, mx)
    assert (r.calibration, r.capture, r.max_rms_px, r.max_err_mm) == ("cal.json", "caps/held", MAX_RMS, MAX_MM)
    assert [f.image for f in r.frames] == names and [c.frame for c in v.checks] == r.frames
    moved = verify.verify_frames(_moved(cal, se3.make_T(np.eye(3), [SHIFT_M, 0, 0])), names, held, Ts)
    assert not moved.result.passed and moved.result.n_failed > 0
    assert not verify.verify_frames(cal, [], [], []).result.passed  # nothing checked: no pass
    with pytest.raises(ExocalError, match="got 1 names, 0 observations and 0 hand poses"):
        verify.verify_frames(cal, ["a.png"], [], [])


def test_each_frame_records_the_3d_limit_it_was_held_to(setup: tuple) -> None:
    """verify.json's per-frame max_err_mm: the calibration's gate grown with the frame's distance beyond its
    reference distance (the limit its reason quotes), a given limit the same at every distance, none without a
    board."""
    sc, cal, held = setup
    names = [f"held/{k}.png" for k in range(len(held))]
    Ts = sc.T_hand_in_world[N_FIT:]
    gate = cal.verify_thresholds
    assert gate is not None and gate.reference_distance_m is not None
    # a reference distance below every frame's: each frame's limit grows, by its own distance
    near = cal.model_copy(update={"verify_thresholds": gate.model_copy(update={"reference_distance_m": 0.1})})
    own = verify.verify_frames(near, names, held, Ts)
    for o, f, c in zip(held, own.result.frames, own.checks, strict=True):
        assert o is not None and c.observed_px is not None and f.max_err_mm is not None
        X = calibration.board_points(near, o.object_points_m)
        T_meas = pnp.solve_pnp(X, c.observed_px, np.asarray(near.K), np.asarray(near.dist)).T_board_in_cam
        grown = gate.max_err_mm * float(np.linalg.norm(T_meas[:3, 3])) / 0.1
        assert f.max_err_mm == pytest.approx(grown, rel=1e-9) and f.max_err_mm > own.result.max_err_mm
    tight = near.model_copy(update={"verify_thresholds": gate.model_copy(update={"max_err_mm": 0.01})})
    failed = [f for f in verify.verify_frames(tight, names, held, Ts).result.frames if not f.passed]
    assert failed and all(f.reason == f"3D error {f.err_mm:.2f} mm > {f.max_err_mm:.2f} mm" for f in failed)
    given = verify.verify_frames(near, names, held, Ts, max_err_mm=9.0).result
    assert [f.max_err_mm for f in given.frames] == [9.0] * len(held)  # a given limit does not grow
    assert verify.check_frame(cal, "x.png", None, Ts[0], MAX_RMS, MAX_MM).frame.max_err_mm is None


def test_held_out_frames_the_fit_saw_are_refused(setup: tuple) -> None:
    """check_held_out: a held-out image with a used frame's digest is refused, under any name; a frame the solve
    rejected, or a calibration that records no digests, is no objection."""
    _, cal, _ = setup
    digests = [f"{i:064x}" for i in range(len(cal.frames))]
    frames = [f.model_copy(update={"image_sha256": d}) for f, d in zip(cal.frames, digests, strict=True)]
    frames[1] = frames[1].model_copy(update={"used": False, "reject_reason": "outlier"})
    cal = cal.model_copy(update={"frames": frames})
    new = f"{999:064x}"
    verify.check_held_out(cal, ["a.png", "b.png"], [new, None], "held/capture.json")  # nothing shared
    verify.check_held_out(cal, ["b.png"], [digests[1]], "held/capture.json")  # the solve did not use it
    with pytest.raises(ExocalError) as exc:
        verify.check_held_out(cal, ["x.png", "frames/002.png"], [digests[0], digests[2]], "held/capture.json")
    msg = str(exc.value)
    assert msg.startswith("held/capture.json: 2 of its 2 frames are images the calibration was fitted on")
    assert "x.png (= frames/000.png), frames/002.png" in msg and "solve did not see" in msg
    old = cal.model_copy(update={"frames": [f.model_copy(update={"image_sha256": None}) for f in frames]})
    verify.check_held_out(old, ["frames/000.png"], [digests[0]], "held/capture.json")  # written before digests
