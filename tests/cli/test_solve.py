"""`exocal solve` via CliRunner: outputs on a synthetic capture; one-line errors and nothing written on bad input."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import synth
from solve_cli import N_FRAMES, copy_capture, no_solve, one_line_error, runner, snapshot

from exocal.cli.app import app
from exocal.schema import CalibrationResult, VerifyResult
from exocal.schema.json_io import load_model

# K in capture.json (fixed intrinsics): the solver's 1-sigma is ~0.08 mm / 0.004 deg on this scene
POS_TOL_MM, ROT_TOL_DEG = 0.5, 0.05
SIM_POS_TOL_MM, SIM_ROT_TOL_DEG = 1.0, 0.1  # the targets of the simulated Panda capture


@pytest.mark.slow
def test_solve_writes_calibration_and_pictures(solved: tuple[Path, object], capture: Path) -> None:
    out, res = solved
    assert res.exit_code == 0, res.output  # type: ignore[attr-defined]
    cal = load_model(CalibrationResult, out / "calibration.json")
    assert cal.mode == "eye_to_hand" and cal.n_poses_used == N_FRAMES and cal.T_cam_world is not None
    assert cal.T_cam_world_pos_err_mm is not None and cal.T_cam_world_pos_err_mm < POS_TOL_MM
    assert cal.T_cam_world_rot_err_deg is not None and cal.T_cam_world_rot_err_deg < ROT_TOL_DEG
    assert cal.T_hand_board_pos_err_mm is not None and cal.T_hand_board_pos_err_mm < POS_TOL_MM
    assert cal.fx_err_pct == 0.0  # K given in capture.json: fixed
    assert cal.rms_reprojection_px < 0.3
    assert cal.captured_at == "2026-12-12T10:00:00Z"
    assert [f.image for f in cal.frames] == [f"frames/{i:03d}.png" for i in range(N_FRAMES)]
    for name in ("aruco_reproject_check.png", "calibrate_output.png"):
        img = cv2.imread(str(out / name))
        assert img is not None and img.size > 0, name
    assert "wrote" in res.output and "calibration.json" in res.output  # type: ignore[attr-defined]
    text = " ".join(res.output.split())  # type: ignore[attr-defined]
    assert "calibrate_output.png: PASS: RMS" in text and "fail > 2 px" in text
    K = cal.K  # the intrinsics the pose holds with, for the camera driver
    assert f"with the intrinsics of calibration.json: fx {K[0][0]:.2f} fy {K[1][1]:.2f}" in text


@pytest.mark.slow
def test_a_frame_listed_twice_counts_once(capture: Path, tmp_path: Path) -> None:
    """The same image under a second frame (a copy) is left out of the fit, said, and named in calibration.json."""
    import json
    import shutil

    cap = copy_capture(capture, tmp_path)
    shutil.copy2(cap / "frames" / "005.png", cap / "frames" / "099.png")
    m = json.loads((cap / "capture.json").read_text())
    m["frames"].append({**m["frames"][5], "image": "frames/099.png"})
    (cap / "capture.json").write_text(json.dumps(m))
    res = runner.invoke(app, ["solve", str(cap), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert "frames/099.png is the same image as frames/005.png (SHA-256): left out of the fit" in " ".join(
        res.output.split()
    )
    cal = load_model(CalibrationResult, tmp_path / "out" / "calibration.json")
    last = cal.frames[-1]
    assert cal.n_poses_used == N_FRAMES and not last.used and last.reject_reason == "the same image as frames/005.png"
    # held out (frame 6 of 12 with --holdout 1) a copy of a fitted image is not verified on: verify would refuse it
    shutil.copy2(cap / "frames" / "000.png", cap / "frames" / "006.png")
    m["frames"] = m["frames"][:N_FRAMES]
    (cap / "capture.json").write_text(json.dumps(m))
    res = runner.invoke(app, ["solve", str(cap), "--out", str(tmp_path / "ho"), "--holdout", "1"])
    said = " ".join(res.output.split())
    assert "frames/006.png is the same image as frames/000.png (SHA-256): left out of the held-out frames" in said
    assert "every held-out frame is a copy of another frame: nothing is left to verify on" in said
    assert f"{N_FRAMES - 1} / 0 (1 copies)" in said  # a copy is no rejection
    assert not (tmp_path / "ho" / "holdout" / "verify.json").exists()


@pytest.mark.slow
def test_holdout_writes_verify(capture: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out), "--holdout", "2"])
    assert res.exit_code == 0, res.output
    cal = load_model(CalibrationResult, out / "calibration.json")
    held = [f for f in cal.frames if f.reject_reason == "held out for verification"]
    assert len(held) == 2 and cal.n_poses_used == N_FRAMES - 2
    v = load_model(VerifyResult, out / "holdout" / "verify.json")
    assert v.passed and v.n_frames == 2 and v.n_failed == 0
    assert sorted(f.image for f in v.frames) == sorted(f.image for f in held)
    assert v.max_frame_err_mm is not None and v.max_frame_err_mm < 1.0


def test_a_second_solve_into_the_same_out_leaves_none_of_the_firsts_files(capture: Path, tmp_path: Path) -> None:
    """A solve without --holdout into a previous --holdout solve's folder removes its holdout/ (and says so), so
    the folder holds one solve's outputs; the calibration records each frame's image digest."""
    out = tmp_path / "out"
    assert runner.invoke(app, ["solve", str(capture), "--out", str(out), "--holdout", "2"]).exit_code == 0
    assert (out / "holdout" / "verify.json").is_file()
    (out / "mujoco_overlay_check.png").write_bytes(b"stale")  # a picture this solve does not draw (no robot)
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert not (out / "holdout").exists() and not (out / "mujoco_overlay_check.png").exists()
    assert "removed" in res.output and "holdout" in res.output and "an earlier run's" in res.output
    assert sorted(p.name for p in out.iterdir()) == ["aruco_reproject_check.png", "calibrate_output.png",
                                                     "calibration.json"]  # fmt: skip
    # with --holdout again: a holdout/ picture the new verify does not draw goes too
    assert runner.invoke(app, ["solve", str(capture), "--out", str(out), "--holdout", "2"]).exit_code == 0
    (out / "holdout" / "mujoco_overlay_check.png").write_bytes(b"stale")
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out), "--holdout", "2"])
    assert res.exit_code == 0 and not (out / "holdout" / "mujoco_overlay_check.png").exists(), res.output
    assert (out / "holdout" / "verify.json").is_file()
    assert f"removed {out / 'holdout' / 'mujoco_overlay_check.png'}" in res.output  # not listed as written
    cal = load_model(CalibrationResult, out / "calibration.json")
    import hashlib

    first = hashlib.sha256((capture / cal.frames[0].image).read_bytes()).hexdigest()
    assert cal.frames[0].image_sha256 == first and len({f.image_sha256 for f in cal.frames}) == N_FRAMES


def test_out_in_the_capture_folder_is_refused(capture: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    no_solve(monkeypatch)
    cap = copy_capture(capture, tmp_path)
    before = snapshot(cap)
    res = runner.invoke(app, ["solve", str(cap), "--out", str(cap)])
    one_line_error(res, f"--out {cap} is the capture folder", "expected a folder of its own")
    assert snapshot(cap) == before


def test_a_stamp_that_is_not_iso_8601_is_refused(capture: Path, tmp_path: Path) -> None:
    import json

    cap = copy_capture(capture, tmp_path)
    manifest = json.loads((cap / "capture.json").read_text())
    manifest["frames"][1]["stamp"] = "yesterday"
    (cap / "capture.json").write_text(json.dumps(manifest))
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(cap), "--out", str(out)])
    one_line_error(res, "capture.json", "frames.1.stamp", "expected an ISO-8601 time", "'yesterday'")
    assert not out.exists()


def test_missing_folder(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(tmp_path / "nope"), "--out", str(out)])
    one_line_error(res, str(tmp_path / "nope"), "capture folder not found")
    assert not out.exists()


def test_invalid_manifest(capture: Path, tmp_path: Path) -> None:
    cap = copy_capture(capture, tmp_path)
    synth.edit_manifest(cap, lambda m: m["camera"].update(image_size=[1920]))
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(cap), "--out", str(out)])
    one_line_error(res, "capture.json", "field 'camera.image_size")
    assert not out.exists()


def test_fewer_than_three_frames_with_the_board(capture: Path, tmp_path: Path) -> None:
    cap = copy_capture(capture, tmp_path)
    blank = np.full((synth.SIZE[1], synth.SIZE[0], 3), 110, np.uint8)
    for i in range(2, N_FRAMES):
        cv2.imwrite(str(cap / "frames" / f"{i:03d}.png"), blank)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(cap), "--out", str(out)])
    one_line_error(res, "too few usable poses: 2 of 12 frames", "need >= 3")
    assert not out.exists()


def test_no_frame_shows_the_board(capture: Path, tmp_path: Path) -> None:
    cap = copy_capture(capture, tmp_path)
    blank = np.full((synth.SIZE[1], synth.SIZE[0], 3), 110, np.uint8)
    for i in range(N_FRAMES):
        cv2.imwrite(str(cap / "frames" / f"{i:03d}.png"), blank)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(cap), "--out", str(out)])
    one_line_error(res, f"in all {N_FRAMES} frames", "no marker of board 'even-larger-4x4'")
    assert not out.exists()


def test_image_of_wrong_size(capture: Path, tmp_path: Path) -> None:
    cap = copy_capture(capture, tmp_path)
    small = cv2.resize(cv2.imread(str(cap / "frames" / "003.png")), (1280, 720))
    cv2.imwrite(str(cap / "frames" / "003.png"), small)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(cap), "--out", str(out)])
    one_line_error(res, "003.png", "image is 1280x720 but capture.json camera.image_size says 1920x1080")
    assert not out.exists()


@pytest.mark.parametrize("args", [[], ["CAPTURE", "--sim"]])
def test_capture_xor_sim(capture: Path, tmp_path: Path, args: list[str]) -> None:
    out = tmp_path / "out"
    argv = ["solve", *(str(capture) if a == "CAPTURE" else a for a in args), "--out", str(out)]
    res = runner.invoke(app, argv)
    one_line_error(res, "give either a CAPTURE_DIR or --sim (not both, not neither)")
    assert not out.exists()


@pytest.mark.parametrize(
    ("spec", "expect"),
    [("0-3,x", "--use-frames '0-3,x': expected frame numbers and ranges like '0-9,12'"),
     ("0-5,40", "--use-frames: frames 40 do not exist (capture has frames 0..11)"),
     ("0-99", "--use-frames: frames 12, 13, 14, 15, 16, 17, 18, 19, ... (88 in all) do not exist")],
)  # fmt: skip
def test_bad_use_frames(capture: Path, tmp_path: Path, spec: str, expect: str) -> None:
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out), "--use-frames", spec])
    one_line_error(res, expect)
    assert not out.exists()


def test_bad_holdout_and_dist_model(capture: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out), "--holdout", "11"])
    one_line_error(res, "--holdout 11", "expected 0..9 frames")
    assert not out.exists()
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out), "--holdout", "1.5"])
    one_line_error(res, "--holdout 1.5", "expected a whole number of frames, or a fraction below 1")
    assert not out.exists()
    for extra in ([], ["--refine-intrinsics"]):  # refused even when K is given (intrinsics fixed)
        res = runner.invoke(app, ["solve", str(capture), "--out", str(out), *extra, "--dist-model", "fisheye"])
        one_line_error(res, "--dist-model: unknown distortion model 'fisheye'", "k1k2p1p2")
        assert not out.exists()


@pytest.mark.slow
def test_solve_sim_end_to_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from exocal.sim.scene import RobotScene

    built = []
    init = RobotScene.__init__

    def counted(self: RobotScene, *a: Any, **k: Any) -> None:
        built.append(1)
        init(self, *a, **k)

    monkeypatch.setattr(RobotScene, "__init__", counted)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", "--sim", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "mujoco_overlay_check.png").is_file() and len(built) == 1  # the overlay drew with the capture's scene
    cal = load_model(CalibrationResult, out / "calibration.json")
    assert cal.T_cam_world_pos_err_mm is not None and cal.T_cam_world_pos_err_mm < SIM_POS_TOL_MM
    assert cal.T_cam_world_rot_err_deg is not None and cal.T_cam_world_rot_err_deg < SIM_ROT_TOL_DEG
    assert (out / "sim_capture" / "capture.json").is_file() and (out / "sim_capture" / "ground_truth.json").is_file()
    assert (out / "aruco_reproject_check.png").is_file() and (out / "calibrate_output.png").is_file()


def test_solve_reports_the_chosen_model_and_the_gate(solved: tuple[Path, object]) -> None:
    out, res = solved
    assert res.exit_code == 0, res.output  # type: ignore[attr-defined]
    cal = load_model(CalibrationResult, out / "calibration.json")
    sel = cal.model_selection
    assert sel is not None and sel.n_folds == 4 and sum(c.chosen for c in sel.candidates) == 1
    assert all(c.heldout_rms_px is not None for c in sel.candidates)
    assert "model: kept the given K" in res.output or "model: refined the given K" in res.output  # type: ignore[attr-defined]
    assert cal.verify_thresholds is not None and cal.verify_thresholds.basis.startswith("from the calibration")
    # the gate's mm limit holds up to its reference distance: the table says so (verify quotes a farther frame's
    # larger limit)
    ref = cal.verify_thresholds.reference_distance_m
    row = [ln for ln in res.output.splitlines() if "3D limit grows beyond" in ln]  # type: ignore[attr-defined]
    assert ref is not None and len(row) == 1 and f"{ref:.2f} m (with the distance)" in row[0], res.output  # type: ignore[attr-defined]


def _shifted_capture(capture: Path, tmp_path: Path) -> Path:
    """Every image paired with the previous frame's robot pose (image i shows pose i + 1)."""
    folder = copy_capture(capture, tmp_path)

    def shift(m: dict) -> None:
        poses = [f["T_hand_in_world"] for f in m["frames"]]
        for k, f in enumerate(m["frames"]):
            f["T_hand_in_world"] = poses[k - 1] if k else poses[-1]

    synth.edit_manifest(folder, shift)
    return folder


@pytest.mark.slow
def test_shifted_pairing_exits_1_and_force_writes_it(capture: Path, tmp_path: Path) -> None:
    folder = _shifted_capture(capture, tmp_path)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(folder), "--out", str(out)])
    one_line_error(res, "images look paired with the robot pose 1 later", "(--force solves the pairing as recorded)")
    assert not (out / "calibration.json").exists()
    res = runner.invoke(app, ["solve", str(folder), "--out", str(out), "--force"])
    assert (out / "calibration.json").is_file(), res.output
    cal = load_model(CalibrationResult, out / "calibration.json")
    assert any("images look paired with the robot pose 1 later" in w for w in cal.warnings)


@pytest.mark.slow
def test_every_model_forced_says_the_rigid_chain_was_asked_for(capture: Path, tmp_path: Path) -> None:
    """All flags given: no model selection and no FK test ran, so the table must not read as a test's verdict."""
    flags = ["--rigid-robot", "--fix-intrinsics", "--assume-exact-board"]
    res = runner.invoke(app, ["solve", str(capture), "--out", str(tmp_path / "out"), *flags])
    assert res.exit_code == 0, res.output
    cal = load_model(CalibrationResult, tmp_path / "out" / "calibration.json")
    assert cal.model_selection is None and cal.robot_fk_sigma_mm is None
    assert "not modelled (--rigid-robot): rigid chain" in res.output and "not significant" not in res.output


@pytest.mark.slow
def test_unusable_solve_exits_1_naming_force_and_force_writes_it(capture: Path, tmp_path: Path) -> None:
    folder = copy_capture(capture, tmp_path)
    order = [5, 9, 0, 7, 2, 11, 4, 1, 10, 3, 8, 6]  # robot poses shuffled: no whole-capture shift explains them

    def shuffle(m: dict) -> None:
        poses = [f["T_hand_in_world"] for f in m["frames"]]
        for f, k in zip(m["frames"], order, strict=True):
            f["T_hand_in_world"] = poses[k]

    synth.edit_manifest(folder, shuffle)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(folder), "--out", str(out)])
    one_line_error(res, "the solve is unusable", "nothing written (--force writes it anyway)")
    assert not out.exists() or not any(out.iterdir())
    res = runner.invoke(app, ["solve", str(folder), "--out", str(out), "--force"])
    assert res.exit_code == 0, res.output
    cal = load_model(CalibrationResult, out / "calibration.json")
    assert any("unusable" in w and "written because forced" in w for w in cal.warnings)


@pytest.mark.slow
def test_a_real_capture_solve_imports_no_renderer_plotter_or_ros_client(capture: Path, tmp_path: Path) -> None:
    """Issue 17: `exocal solve` on a capture folder (no --sim, no robot to overlay) never imports mujoco,
    matplotlib or roslibpy (checked in a fresh process, after the pictures are written)."""
    code = (
        "import sys\nfrom exocal.cli.app import main\n"
        f"sys.argv = ['exocal', 'solve', {str(capture)!r}, '--out', {str(tmp_path / 'out')!r}]\n"
        "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'mujoco', 'matplotlib', 'roslibpy'}))"
    )
    root = str(Path(__file__).resolve().parents[2])  # this checkout's exocal, as the test process imports it
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)}
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "out" / "calibrate_output.png").is_file()
    assert res.stdout.strip().splitlines()[-1] == "[]"


def test_solve_prints_the_pose_and_every_file_written(solved: tuple[Path, object]) -> None:
    out, res = solved
    text = res.output  # type: ignore[attr-defined]
    cal = load_model(CalibrationResult, out / "calibration.json")
    T = np.asarray(cal.T_cam_world)
    from result_samples import quat_xyzw

    from exocal.geometry import se3

    assert "camera_optical_frame in world (T_child_in_parent):" in text
    assert "xyz [m]        " + " ".join(f"{v:+.5f}" for v in T[:3, 3]) in text
    assert "quat xyzw      " + " ".join(f"{v:+.6f}" for v in quat_xyzw(T[:3, :3])) in text
    assert "rpy [deg]      " + " ".join(f"{v:+.3f}" for v in np.degrees(se3.R_to_rpy(T[:3, :3]))) in text
    listed = [ln.strip().split(": ")[0] for ln in text.split("wrote:")[1].splitlines() if ln.strip()]
    assert listed[0] == str(out / "calibration.json")
    assert str(out / "calibrate_output.png") in listed and str(out / "aruco_reproject_check.png") in listed
    for p in listed:
        assert Path(p).is_file(), p
    assert text.index("RMS reprojection") < text.index("camera_optical_frame in world")  # below the table


@pytest.mark.slow
def test_solve_sim_with_a_charuco_hand_board_and_verify(tmp_path: Path) -> None:
    import json

    from exocal import boards

    plist = json.loads((Path(__file__).resolve().parents[2] / "examples" / "panda_calib_poses.json").read_text())
    plist["poses"] = plist["poses"][::3]  # 7 poses keep it quick
    poses = tmp_path / "poses.json"
    poses.write_text(json.dumps(plist))
    out = tmp_path / "out"
    args = ["solve", "--sim", "--board", "charuco-a4-6x8-25mm", "--poses", str(poses), "--holdout", "2"]
    res = runner.invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    cal = load_model(CalibrationResult, out / "calibration.json")
    assert cal.board.kind == "charuco" and cal.board == boards.load_board("charuco-a4-6x8-25mm")
    assert cal.T_cam_world_pos_err_mm is not None and cal.T_cam_world_pos_err_mm < SIM_POS_TOL_MM
    assert cal.T_cam_world_rot_err_deg is not None and cal.T_cam_world_rot_err_deg < SIM_ROT_TOL_DEG
    used = [f for f in cal.frames if f.used]
    assert len(used) == 5 and all(f.n_corners > 8 and f.n_markers_added >= 0 for f in used)
    assert abs(cal.board_scale - 1.0) < 0.002  # the print-scale estimate works on ChArUco corners
    v = load_model(VerifyResult, out / "holdout" / "verify.json")
    assert v.passed and v.n_frames == 2
    # exocal verify of the whole capture: refused, 5 of its frames are the fit's (the same image files)
    r = runner.invoke(
        app, ["verify", str(out / "calibration.json"), str(out / "sim_capture"), "--out", str(tmp_path / "v")]
    )
    assert r.exit_code == 1 and "5 of its 7 frames are images the calibration was fitted on" in r.output
    assert len(r.output.strip().splitlines()) == 1 and not (tmp_path / "v").exists()
    # ... and of a capture of the two held-out frames only (the ChArUco board through the verify command)
    held = tmp_path / "held"
    shutil.copytree(out / "sim_capture", held)
    manifest = json.loads((held / "capture.json").read_text())
    keep = [f.image for f in cal.frames if f.reject_reason == "held out for verification"]
    manifest["frames"] = [f for f in manifest["frames"] if f["image"] in keep]
    (held / "capture.json").write_text(json.dumps(manifest))
    r = runner.invoke(app, ["verify", str(out / "calibration.json"), str(held), "--out", str(tmp_path / "v")])
    assert r.exit_code == 0, r.output
    assert load_model(VerifyResult, tmp_path / "v" / "verify.json").n_frames == 2
