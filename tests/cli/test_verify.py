"""`exocal verify` through typer's CliRunner: pass / fail exit codes, verify.json, failing frames named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import synth
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.handeye import result as calibration
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.schema import CalibrationResult, VerifyResult
from exocal.schema.json_io import load_model, save_model

N_FIT, HELD = 12, [12, 13, 14, 15]
SHIFT_M = 0.005
runner = CliRunner()


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(calibration.json solved from frames 0..11, capture folder of the held-out frames 12..15)."""
    root = tmp_path_factory.mktemp("cli_verify")
    sc = synth.make_scene(np.random.default_rng(51), N_FIT + len(HELD))
    obs = synth.observations(sc, np.random.default_rng(52), 0.15)
    out = solve_chain(obs[:N_FIT], sc.T_hand_in_world[:N_FIT], synth.SIZE, SolveOptions(K_hint=sc.K))
    cal = calibration.build_result(out, sc.board, [f"frames/{i:03d}.png" for i in range(N_FIT)], synth.SIZE, None)
    save_model(cal, root / "calibration.json")
    synth.write_capture(root / "held", sc, with_K=True, frames=HELD)
    return root / "calibration.json", root / "held"


def _moved(cal_path: Path, tmp_path: Path) -> Path:
    data = json.loads(cal_path.read_text())
    data["T_cam_world"][0][3] += SHIFT_M  # the camera 5 mm along world x
    p = tmp_path / "moved.json"
    p.write_text(json.dumps(data))
    return p


@pytest.mark.slow
def test_correct_calibration_passes(files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, held = files
    out = tmp_path / "out"
    res = runner.invoke(app, ["verify", str(cal), str(held), "--out", str(out)], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    v = load_model(VerifyResult, out / "verify.json")
    assert v.passed and v.n_frames == len(HELD) and v.n_failed == 0
    assert [f.image for f in v.frames] == [f"frames/{i:03d}.png" for i in HELD]
    table = [ln for ln in res.output.splitlines() if ln.startswith("│")]  # each frame's name whole at 80 columns
    assert [ln.split("│")[1].strip() for ln in table] == [f.image for f in v.frames] and "…" not in res.output
    assert v.max_frame_err_mm is not None and v.max_frame_err_mm < 1.0
    assert v.rms_px is not None and v.rms_px < 0.5
    assert "exocal verify: PASS" in res.output and "failed frames" not in res.output
    assert (out / "aruco_reproject_check.png").is_file()


def test_a_poor_fits_own_gate_is_said_to_be_as_wide(files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, held = files
    data = json.loads(cal.read_text())
    data["warnings"] = [*data["warnings"], "poor fit: RMS 10.85 px, 6x what each frame alone allows (test)"]
    poor = tmp_path / "poor.json"
    poor.write_text(json.dumps(data))
    res = runner.invoke(app, ["verify", str(poor), str(held), "--out", str(tmp_path / "v")])
    said = " ".join(res.output.split())
    assert f"warning: {poor}: poor fit: RMS 10.85 px" in said and "--max-rms-px / --max-err-mm set a gate" in said
    res = runner.invoke(app, ["verify", str(poor), str(held), "--out", str(tmp_path / "v2"), "--max-rms-px", "2",
                              "--max-err-mm", "3"])  # fmt: skip
    assert "poor fit" not in res.output  # a gate of the user's own: nothing to warn about


def test_moved_camera_fails_and_names_the_frames(files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, held = files
    out = tmp_path / "out"
    res = runner.invoke(app, ["verify", str(_moved(cal, tmp_path)), str(held), "--out", str(out)])
    assert res.exit_code == 1, res.output
    v = load_model(VerifyResult, out / "verify.json")
    assert not v.passed and v.n_failed == len(HELD)
    assert v.median_err_mm is not None and abs(v.median_err_mm - SHIFT_M * 1000) < 1.0
    assert "exocal verify: FAIL" in res.output
    line = next(ln for ln in res.output.splitlines() if ln.startswith("failed frames:"))
    for i in HELD:
        assert f"frames/{i:03d}.png (" in line
    assert "3D error" in line and " mm > " in line  # limits from the calibration itself


def test_thresholds_are_options(files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, held = files
    out = tmp_path / "out"
    res = runner.invoke(
        app,
        ["verify", str(_moved(cal, tmp_path)), str(held), "--out", str(out), "--max-err-mm", "8", "--max-rms-px", "20"],
    )
    assert res.exit_code == 0, res.output
    v = load_model(VerifyResult, out / "verify.json")
    assert v.passed and v.max_err_mm == 8.0 and v.max_rms_px == 20.0


def _bad_capture(held: Path, tmp_path: Path, **update: object) -> Path:
    import shutil

    dst = tmp_path / "held"
    shutil.copytree(held, dst)
    m = json.loads((dst / "capture.json").read_text())
    for k, v in update.items():
        if k == "image_size":
            m["camera"]["image_size"] = v
        else:
            m[k] = v
    (dst / "capture.json").write_text(json.dumps(m))
    return dst


def _resized_board() -> dict:
    """The calibrated board's spec under another name, its markers 20 mm: another board to verify."""
    from exocal import boards

    spec = boards.load_board("even-larger-4x4").model_dump()
    return {**spec, "name": "mine", "marker_length_m": 0.02}


@pytest.mark.parametrize(
    ("update", "expect"),
    [({"image_size": [1280, 720]}, "camera.image_size [1280, 720] differs from the calibration's image_size"),
     ({"board": "hand-4x2"}, "board 'hand-4x2' (ids 242..249) is not the calibrated board 'even-larger-4x4'"),
     ({"mode": "eye_in_hand"}, "mode 'eye_in_hand' but the calibration is 'eye_to_hand'"),
     ({"board": _resized_board()}, "board 'mine' differs from the calibrated board 'even-larger-4x4' in "
                                   "marker_length_m (0.02 here, ")],
)  # fmt: skip
def test_mismatched_capture(files: tuple[Path, Path], tmp_path: Path, update: dict, expect: str) -> None:
    cal, held = files
    cap = _bad_capture(held, tmp_path, **update)
    out = tmp_path / "out"
    res = runner.invoke(app, ["verify", str(cal), str(cap), "--out", str(out)])
    assert res.exit_code == 1
    err = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and expect in err[0] and "capture.json" in err[0], res.output
    assert not out.exists()


def test_bad_calibration_file_and_station_args(files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, held = files
    out = tmp_path / "out"
    (tmp_path / "bad.json").write_text(json.dumps({"schema_version": "exocal.calibration/1"}))
    res = runner.invoke(app, ["verify", str(tmp_path / "bad.json"), str(held), "--out", str(out)])
    assert res.exit_code == 1 and "bad.json: not a valid CalibrationResult: field" in res.output
    res = runner.invoke(app, ["verify", str(cal), str(held), "--out", str(out), "--arm", "arm1"])
    assert res.exit_code == 1 and "--station and --arm go together" in res.output
    assert not out.exists()
    (tmp_path / "file").write_text("x")
    res = runner.invoke(app, ["verify", str(cal), str(held), "--out", str(tmp_path / "file")])
    err = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 1 and len(err) == 1 and "exists and is not a folder" in err[0], res.output


@pytest.fixture(scope="module")
def wrist_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(eye-in-hand calibration.json with the true T_cam_in_hand, capture of the arm1 base board)."""
    from exocal import boards
    from exocal.geometry import se3

    root = tmp_path_factory.mktemp("cli_wrist")
    spec = boards.load_board("coarse-3x3-arm1")
    T_board_in_base = se3.make_T(np.eye(3), [0.17523, -0.0196, -0.0041])  # examples/station_single.json
    T_cam_in_hand = se3.make_T(se3.rpy_to_R([0.05, -0.1, 1.5]), [0.06, 0.02, 0.04])
    rng = np.random.default_rng(61)
    Th, Tbc = [], []
    for _ in range(3):
        eye = T_board_in_base[:3, 3] + np.array([0.08, 0.03, 0.35]) + rng.uniform(-0.04, 0.04, 3)
        T_cam_in_base = synth.look_at(eye, T_board_in_base[:3, 3])
        Th.append(T_cam_in_base @ se3.invert(T_cam_in_hand))
        Tbc.append(se3.invert(T_cam_in_base) @ T_board_in_base)
    scene = synth.Scene("eye_in_hand", spec, T_cam_in_hand, T_board_in_base, Th, Tbc, synth.K_TRUE, np.zeros(5), 1.0)
    synth.write_capture(root / "wrist", scene, with_K=True)
    hand_board = boards.load_board("even-larger-4x4")
    cal = CalibrationResult(
        exocal_version="test", mode="eye_in_hand", T_cam_hand=T_cam_in_hand.tolist(), T_world_board=np.eye(4).tolist(),
        K=synth.K_TRUE.tolist(), dist=[0.0] * 5, image_size=synth.SIZE, captured_at=None, n_poses_used=12,
        rms_reprojection_px=0.2, board=hand_board, uncertainty={}, frames=[],
    )  # fmt: skip
    save_model(cal, root / "calibration.json")
    return root / "calibration.json", root / "wrist"


def test_wrist_verify_with_station(wrist_files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, cap = wrist_files
    station = Path(__file__).resolve().parents[2] / "examples" / "station_single.json"
    args = ["--station", str(station), "--arm", "arm1"]
    out = tmp_path / "out"
    res = runner.invoke(app, ["verify", str(cal), str(cap), "--out", str(out), *args])
    assert res.exit_code == 0, res.output
    v = load_model(VerifyResult, out / "verify.json")
    assert v.passed and v.n_frames == 3 and v.max_frame_err_mm is not None and v.max_frame_err_mm < 0.5
    # the same capture without the station is the wrong board for this calibration
    res = runner.invoke(app, ["verify", str(cal), str(cap), "--out", str(tmp_path / "o2")])
    assert res.exit_code == 1 and "is not the calibrated board 'even-larger-4x4'" in res.output
    # a station whose arm has another base board than the frames show: named as the base board, not "calibrated"
    other = json.loads(station.read_text())
    other["arms"][0]["board"] = "coarse-3x3-arm2"
    (tmp_path / "other.json").write_text(json.dumps(other))
    res = runner.invoke(app, ["verify", str(cal), str(cap), "--out", str(tmp_path / "o3"), "--station",
                              str(tmp_path / "other.json"), "--arm", "arm1"])  # fmt: skip
    assert res.exit_code == 1 and "is not arm arm1's base board (--station) 'coarse-3x3-arm2'" in res.output
    # a camera-in-hand result 5 mm off fails against the base board
    data = json.loads(cal.read_text())
    data["T_cam_hand"][1][3] += SHIFT_M
    (tmp_path / "off.json").write_text(json.dumps(data))
    res = runner.invoke(app, ["verify", str(tmp_path / "off.json"), str(cap), "--out", str(tmp_path / "o3"), *args])
    assert res.exit_code == 1, res.output
    assert load_model(VerifyResult, tmp_path / "o3" / "verify.json").n_failed == 3


@pytest.mark.parametrize(
    ("field", "expect"),
    [("T_cam_world", "field 'T_cam_world': expected a 4x4 pose (mode eye_to_hand needs T_cam_world and T_hand_board)"),
     ("T_hand_board", "field 'T_hand_board': expected a 4x4 pose")],
)  # fmt: skip
def test_null_pose_is_refused_by_the_schema(files: tuple[Path, Path], tmp_path: Path, field: str, expect: str) -> None:
    cal, held = files
    data = json.loads(cal.read_text())
    data[field] = None
    bad = tmp_path / "null_pose.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "out"
    out.mkdir()
    (out / "verify.json").write_text("previous good output\n")
    res = runner.invoke(app, ["verify", str(bad), str(held), "--out", str(out)])
    assert res.exit_code == 1 and isinstance(res.exception, SystemExit)
    err = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "null_pose.json: not a valid CalibrationResult" in err[0] and expect in err[0], res.output
    assert "Traceback" not in res.output
    assert [p.name for p in out.iterdir()] == ["verify.json"]
    assert (out / "verify.json").read_text() == "previous good output\n"


def test_out_under_a_file_is_refused_before_loading(files: tuple[Path, Path], tmp_path: Path) -> None:
    cal, held = files
    (tmp_path / "file").write_text("x")
    out = tmp_path / "file" / "out"
    res = runner.invoke(app, ["verify", str(cal), str(held), "--out", str(out)])
    err = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 1 and len(err) == 1, res.output
    assert f"--out {out}: cannot create the folder" in err[0] and "is a file, not a folder" in err[0]
    assert (tmp_path / "file").read_text() == "x"


@pytest.mark.parametrize("flag", ["--max-rms-px", "--max-err-mm"])
def test_nan_threshold_is_refused(files: tuple[Path, Path], tmp_path: Path, flag: str) -> None:
    """A NaN threshold would let every frame pass the gate."""
    cal, held = files
    out = tmp_path / "out"
    res = runner.invoke(app, ["verify", str(cal), str(held), "--out", str(out), flag, "nan"])
    err = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert res.exit_code == 1 and len(err) == 1 and f"{flag}: expected a finite number > 0" in err[0], res.output
    assert not out.exists()


def test_picture_verdict_judges_each_frame_by_its_own_distance_grown_limit() -> None:
    """A far frame's 3D limit grows with its distance: the banner names the frame closest to ITS limit and
    quotes that limit (it compared the largest error with the base limit: WARN at 4.5 of 5.0 mm, a frame
    whose own limit is 10 mm)."""
    from exocal.cli.commands.verify_run import picture_verdict
    from exocal.schema import VerifyFrame

    def frame(err_mm: float, limit_mm: float | None) -> VerifyFrame:
        return VerifyFrame(
            image="f.png",
            rms_px=1.0,
            err_mm=err_mm,
            along_ray_mm=0.0,
            across_ray_mm=0.0,
            rot_err_deg=0.0,
            n_corners=24,
            passed=True,
            max_err_mm=limit_mm,
        )

    def result(*frames: VerifyFrame) -> VerifyResult:
        return VerifyResult(
            exocal_version="t",
            calibration="c",
            capture="k",
            max_rms_px=4.0,
            max_err_mm=5.0,
            rms_px=1.0,
            median_err_mm=1.0,
            max_frame_err_mm=max(f.err_mm or 0 for f in frames),
            n_frames=len(frames),
            n_failed=0,
            passed=True,
            frames=list(frames),
        )

    far_ok = picture_verdict(result(frame(1.0, 5.0), frame(4.5, 10.0)))
    assert far_ok.level == "PASS" and "3D 4.50 mm (limit 10.00 mm)" in far_ok.text
    near_close = picture_verdict(result(frame(4.2, 5.0), frame(4.5, 10.0)))
    assert near_close.level == "WARN" and "3D 4.20 mm (limit 5.00 mm)" in near_close.text
    old_file = picture_verdict(result(frame(1.0, None), frame(4.5, None)))
    assert old_file.level == "WARN" and "(limit 5.00 mm)" in old_file.text  # no per-frame limit: the summary's
