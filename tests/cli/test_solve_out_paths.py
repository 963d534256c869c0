"""`exocal solve` via CliRunner: a bad --out or bad poses give one line, write nothing, and leave a previous good
output as it was (issue 16)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import synth
from solve_cli import copy_capture, no_solve, one_line_error, runner, snapshot

from exocal.cli.app import app
from exocal.schema import CalibrationResult
from exocal.schema.json_io import load_model

# --- bad --out and bad poses: one line, nothing written, a previous good output untouched (issue 16) ---


@pytest.fixture
def previous_out(solved: tuple[Path, object], tmp_path: Path) -> Path:
    """An --out folder holding a previous good solve."""
    out = tmp_path / "prev_out"
    shutil.copytree(solved[0], out)
    return out


def _clean_exit(res: object) -> None:
    assert "Traceback" not in res.output  # type: ignore[attr-defined]
    assert isinstance(res.exception, SystemExit)  # type: ignore[attr-defined]


def test_out_under_a_regular_file_fails_before_solving(
    capture: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    no_solve(monkeypatch)
    blocker = tmp_path / "notes.txt"
    blocker.write_text("keep me")
    for out in (blocker / "out", blocker):
        res = runner.invoke(app, ["solve", str(capture), "--out", str(out)])
        one_line_error(res, f"--out {out}", str(blocker))
        _clean_exit(res)
    assert blocker.read_text() == "keep me"


def test_out_under_proc_is_unwritable_even_for_root(capture: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    no_solve(monkeypatch)
    out = Path("/proc/exocal-test-out")  # nobody, root included, can create files in /proc
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out)])
    one_line_error(res, f"--out {out}", "cannot write in /proc", "expected a writable folder")
    _clean_exit(res)
    assert not out.exists()


def test_read_only_out_fails_fast_and_keeps_the_previous_output(
    capture: Path, previous_out: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Injected check (root ignores permission bits): the probe of --out is refused by the OS."""
    import exocal.schema.json_io as json_io

    no_solve(monkeypatch)
    before = snapshot(previous_out)

    def refuse(folder: Path) -> None:
        raise PermissionError(13, "Permission denied", str(folder))

    monkeypatch.setattr(json_io, "_probe_writable", refuse)
    res = runner.invoke(app, ["solve", str(capture), "--out", str(previous_out)])
    one_line_error(res, f"--out {previous_out}", "cannot write in", "Permission denied")
    _clean_exit(res)
    assert snapshot(previous_out) == before


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root ignores permission bits (chmod)")
def test_read_only_out_by_permissions(capture: Path, previous_out: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    no_solve(monkeypatch)
    before = snapshot(previous_out)
    previous_out.chmod(0o555)
    try:
        res = runner.invoke(app, ["solve", str(capture), "--out", str(previous_out)])
    finally:
        previous_out.chmod(0o755)
    one_line_error(res, f"--out {previous_out}", "cannot write in")
    _clean_exit(res)
    assert snapshot(previous_out) == before


@pytest.mark.slow
def test_a_picture_write_failure_is_one_line_and_leaves_no_temp_file(
    capture: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A write failing after the check (disk full, ...) is a clean error; no half-written picture stays."""
    import exocal.report.pictures as pictures

    def full(path: Path, _image: np.ndarray) -> None:
        path.write_bytes(b"half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pictures, "_imwrite", full)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out)])
    one_line_error(res, "aruco_reproject_check.png: cannot write", "No space left on device")
    _clean_exit(res)
    assert not (out / "calibration.json").exists()
    assert [p.name for p in out.rglob("*") if ".tmp" in p.name] == []


def _joint_capture(capture: Path, tmp_path: Path, edit: Callable[[dict], object]) -> Path:
    cap = copy_capture(capture, tmp_path)
    synth.edit_manifest(cap, edit)
    return cap


def _nan_joints(m: dict) -> None:
    m["robot"] = {"model": "panda"}
    m["frames"][3]["T_hand_in_world"] = None
    m["frames"][3]["joint_positions"] = [0.0, -0.5, 0.0, float("nan"), 0.0, 1.6, 0.8]


def _absurd_pose(m: dict) -> None:
    m["frames"][3]["T_hand_in_world"][0][3] = 1e300


def _mm_poses(m: dict) -> None:  # every translation in millimetres (the synthetic hand is ~0.5 m out)
    for f in m["frames"]:
        f["T_hand_in_world"] = [[*row[:3], row[3] * 1000.0] for row in f["T_hand_in_world"][:3]] + [[0, 0, 0, 1]]


def _one_mm_pose(m: dict) -> None:
    row = m["frames"][4]["T_hand_in_world"]
    m["frames"][4]["T_hand_in_world"] = [[*r[:3], r[3] * 1000.0] for r in row[:3]] + [[0, 0, 0, 1]]


@pytest.mark.parametrize(
    ("edit", "expect"),
    [(_nan_joints, ("capture.json", "field 'frames.3.joint_positions.3'", "finite number")),
     (_absurd_pose, ("capture.json", "field 'frames.3.T_hand_in_world'", "at most 1000 m", "1e+300")),
     (_mm_poses, ("capture.json", "the robot poses put the hand", "millimetres given?", "--position-units mm")),
     (_one_mm_pose, ("capture.json", "T_hand_in_world of frames.4 (", "is beyond 50 m"))],
)  # fmt: skip
def test_bad_pose_names_the_frame(
    capture: Path, previous_out: Path, tmp_path: Path, edit: Callable[[dict], object], expect: tuple[str, ...]
) -> None:
    cap = _joint_capture(capture, tmp_path, edit)
    before = snapshot(previous_out)
    res = runner.invoke(app, ["solve", str(cap), "--out", str(previous_out)])
    one_line_error(res, *expect)
    _clean_exit(res)
    assert snapshot(previous_out) == before


@pytest.mark.parametrize("n", [1, 2])
def test_one_or_two_frames_say_how_many_the_fit_needs(
    capture: Path, previous_out: Path, tmp_path: Path, n: int
) -> None:
    cap = _joint_capture(capture, tmp_path, lambda m: m.update(frames=m["frames"][:n]))
    before = snapshot(previous_out)
    res = runner.invoke(app, ["solve", str(cap), "--out", str(previous_out)])
    line = one_line_error(res, "capture.json", f"has {n} frame", "needs at least 3")
    assert "--holdout" not in line
    _clean_exit(res)
    assert snapshot(previous_out) == before


@pytest.mark.parametrize(
    ("args", "expect"),
    [(["--holdout", "nan"], "--holdout: expected a finite number >= 0"),
     (["--board-scale", "0"], "--board-scale: expected a finite number > 0"),
     (["--noise-px", "-1"], "--noise-px: expected a finite number >= 0"),
     (["--min-corners", "-5"], "--min-corners: expected at least 4 corners"),
     (["--use-frames", "5-2"], "the range '5-2' is empty")],
)  # fmt: skip
def test_nonsense_numbers_are_refused_before_solving(
    capture: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, args: list[str], expect: str
) -> None:
    if args[0] != "--use-frames":  # --use-frames is parsed before the solve, the others before loading
        no_solve(monkeypatch)
    out = tmp_path / "out"
    res = runner.invoke(app, ["solve", str(capture), "--out", str(out), *args])
    one_line_error(res, expect)
    _clean_exit(res)
    assert not out.exists()


@pytest.mark.slow
def test_workers_option_checked_and_one_process_gives_the_same_solve(
    solved: tuple[Path, object], capture: Path, tmp_path: Path
) -> None:
    """--workers 1 (no pool) solves exactly as the default pool of detection workers; -1 is refused."""
    one_line_error(
        runner.invoke(app, ["solve", str(capture), "--out", str(tmp_path / "x"), "--workers", "-1"]), "--workers"
    )
    out, res = solved
    assert res.exit_code == 0, res.output  # type: ignore[attr-defined]
    res1 = runner.invoke(app, ["solve", str(capture), "--out", str(tmp_path / "one"), "--workers", "1"])
    assert res1.exit_code == 0, res1.output
    a = load_model(CalibrationResult, out / "calibration.json")
    b = load_model(CalibrationResult, tmp_path / "one" / "calibration.json")
    np.testing.assert_array_equal(np.asarray(a.T_cam_world), np.asarray(b.T_cam_world))
    assert a.rms_reprojection_px == b.rms_reprojection_px


def test_bad_fk_prior(capture: Path, tmp_path: Path) -> None:
    """--fk-prior: a known name, not with --rigid-robot, and 'joints' only where the capture records joints."""
    out = tmp_path / "out"
    for extra, expect in (
        (["--fk-prior", "elastic"], ("--fk-prior", "expected joints or hand-pose")),
        (["--fk-prior", "hand-pose", "--rigid-robot"], ("--fk-prior", "--rigid-robot")),
        (["--fk-prior", "joints"], ("FK prior 'joints' needs", "joint_positions", "use the hand-pose prior")),
    ):
        res = runner.invoke(app, ["solve", str(capture), "--out", str(out), *extra])
        one_line_error(res, *expect)
        assert not out.exists()
