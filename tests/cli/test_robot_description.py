"""`--urdf FILE --base-link B --hand-link H`: capture and drive a URDF robot; solve recomputes FK from joints."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sim_cli import FAST, first_poses
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.geometry import kinematics
from exocal.schema import CalibrationResult, CaptureManifest
from exocal.schema import json_io as io

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]
URDF = ROOT / "tests" / "data" / "panda.urdf"
LINKS = ["--urdf", str(URDF), "--base-link", "panda_link0", "--hand-link", "panda_hand"]
FK_TOL = 1e-9  # URDF FK vs the DH Panda
SIM_POS_TOL_MM = 0.5  # camera position error vs the simulator's truth (an 8-frame half-size capture)
SIM_ROT_TOL_DEG = 0.05
#: poses of the URDF capture: 8 keep a 13x margin on the camera error (0.037 mm / 0.002 deg at 8 poses,
#: 0.022 mm / 0.001 deg at 10, measured); what the test checks (FK from the description) needs no more
N_URDF_POSES = 8


@pytest.mark.slow
def test_joint_only_capture_of_a_urdf_robot_solves(tmp_path):
    out = tmp_path / "cap"
    poses = first_poses(tmp_path, N_URDF_POSES)
    args = ["capture", "--out", str(out), "--poses", str(poses), "--camera", "sim:0.5", "--sim"]
    # the arm 4x faster than real time (--time-scale); tests/cli/test_capture.py keeps real-time captures
    r = runner.invoke(app, [*args, "--auto", *FAST, "--time-scale", "4", *LINKS])
    assert r.exit_code == 0, r.output
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert m.robot is not None and m.robot.model == "description:panda.urdf"
    assert m.robot.description == str(URDF.resolve())
    assert (m.robot.base_link, m.robot.hand_link) == ("panda_link0", "panda_hand")
    dh = kinematics.panda()
    for f in m.frames:
        assert np.allclose(f.T_hand_in_world, dh.T_hand_in_world(f.joint_positions), atol=FK_TOL)
    # joint-only: drop the recorded poses, so solve must recompute FK from the description
    raw = json.loads((out / "capture.json").read_text())
    for f in raw["frames"]:
        f.pop("T_hand_in_world")
    (out / "capture.json").write_text(json.dumps(raw))
    r = runner.invoke(app, ["solve", str(out), "--out", str(tmp_path / "sol")])
    assert r.exit_code == 0, r.output
    cal = io.load_model(CalibrationResult, tmp_path / "sol" / "calibration.json")
    # solve scores itself against ground_truth.json beside the capture
    assert cal.T_cam_world_pos_err_mm is not None and cal.T_cam_world_rot_err_deg is not None
    assert cal.T_cam_world_pos_err_mm < SIM_POS_TOL_MM
    assert cal.T_cam_world_rot_err_deg < SIM_ROT_TOL_DEG
    truth = np.asarray(json.loads((out / "ground_truth.json").read_text())["T_cam_in_world"])
    assert np.linalg.norm(np.asarray(cal.T_cam_world)[:3, 3] - truth[:3, 3]) * 1e3 < SIM_POS_TOL_MM


def test_solve_refuses_a_moved_description(tmp_path):
    cap = tmp_path / "cap"
    cap.mkdir()
    manifest = {
        "format": "exocal.capture/1",
        "mode": "eye_to_hand",
        "board": "even-larger-4x4",
        "camera": {"image_size": [64, 48]},
        "robot": {"model": "description:x.urdf", "description": "x.urdf", "base_link": "a", "hand_link": "b"},
        "frames": [{"image": "frames/000.png", "joint_positions": [0.0] * 7}],
    }
    (cap / "capture.json").write_text(json.dumps(manifest))
    r = runner.invoke(app, ["solve", str(cap), "--out", str(tmp_path / "sol")])
    assert r.exit_code == 1
    assert "x.urdf" in r.output and "robot description not found" in r.output


@pytest.mark.slow
def test_drive_poses_with_a_urdf_robot(tmp_path):
    r = runner.invoke(app, ["drive-poses", str(first_poses(tmp_path, 2)), "--sim", "--auto", *FAST, *LINKS])
    assert r.exit_code == 0, r.output
    assert "done: 2 moves" in r.output


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--urdf", str(URDF), "--base-link", "panda_link0"], "needs --hand-link"),
        (["--hand-link", "panda_hand"], "need --urdf FILE"),
        (["--robot", "fr3", *LINKS], "exclude each other"),
        (["--urdf", str(URDF), "--base-link", "panda_link0", "--hand-link", "tool0"], "--hand-link: no link 'tool0'"),
    ],
)
def test_bad_robot_options(tmp_path, extra, message):
    r = runner.invoke(app, ["drive-poses", str(first_poses(tmp_path, 1)), "--sim", "--auto", *extra])
    assert r.exit_code == 1
    assert message in r.output


@pytest.mark.slow
def test_render_test_with_a_urdf_robot(tmp_path):
    out = tmp_path / "rt.png"
    args = ["render-test", "--pose-index", "2", "--robot-xml", str(URDF), "--hand-body", "panda_hand"]
    r = runner.invoke(app, [*args, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "found 16/16 markers of even-larger-4x4" in " ".join(r.output.split())
    assert out.is_file()
