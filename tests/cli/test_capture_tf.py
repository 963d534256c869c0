"""`exocal capture --pose-source tf:PARENT:CHILD`: hand poses from the simulated arm's TF tree over rosbridge."""

from __future__ import annotations

import json
import shutil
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
MODEL = kinematics.panda()
TF_FK_TOL = 1e-9  # the still TF pose vs the FK of the joints read after the same frame [m, rotation entries]
SAME_CALIBRATION_M = 1e-6  # the target: TF-sourced = joint-sourced calibration
#: poses of the TF-sourced capture: the claim (TF = FK poses, hence the same calibration) holds for any count;
#: 8 (as test_capture's solve) keeps the accuracy check's margin: 0.04 mm vs 0.5 mm (10 poses: 0.02 mm; 6: 0.47 mm)
N_TF_POSES = 8
#: the multi-pose captures run the simulated arm 4x faster than real time (--time-scale: shorter moves and
#: stillness window, the same settle tolerance); the 1-pose captures here and tests/cli/test_capture.py's
#: keep real time
REHEARSAL = ["--time-scale", "4"]


def _capture(tmp_path: Path, out: Path, n: int, *extra: str):  # type: ignore[no-untyped-def]
    args = ["capture", "--out", str(out), "--poses", str(first_poses(tmp_path, n)), "--camera", "sim:0.5", "--sim"]
    return runner.invoke(app, [*args, "--auto", *FAST, *extra])


@pytest.mark.slow
def test_tf_sourced_capture_gives_the_joint_sourced_calibration(tmp_path):
    out = tmp_path / "tf"
    r = _capture(tmp_path, out, N_TF_POSES, "--pose-source", "tf:world:panda_hand", *REHEARSAL)
    assert r.exit_code == 0, r.output
    assert "hand poses from TF: world -> panda_link0 -> " in r.output
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert m.robot is not None
    assert (m.robot.pose_source, m.robot.tf_parent_frame, m.robot.tf_child_frame) == ("tf", "world", "panda_hand")
    for f in m.frames:
        assert np.allclose(f.T_hand_in_world, MODEL.T_hand_in_world(f.joint_positions), atol=TF_FK_TOL)
    # the same frames with the FK of the joints as hand poses
    joints = tmp_path / "joints"
    shutil.copytree(out, joints)
    raw = json.loads((joints / "capture.json").read_text())
    for f in raw["frames"]:
        f["T_hand_in_world"] = MODEL.T_hand_in_world(f["joint_positions"]).tolist()
    (joints / "capture.json").write_text(json.dumps(raw))
    cals = []
    for cap in (out, joints):
        r = runner.invoke(app, ["solve", str(cap), "--out", str(tmp_path / f"sol_{cap.name}")])
        assert r.exit_code == 0, r.output
        cals.append(io.load_model(CalibrationResult, tmp_path / f"sol_{cap.name}" / "calibration.json"))
    for name in ("T_cam_world", "T_hand_board"):
        a, b = (np.asarray(getattr(c, name)) for c in cals)
        assert np.linalg.norm(a[:3, 3] - b[:3, 3]) < SAME_CALIBRATION_M
        assert np.abs(a[:3, :3] - b[:3, :3]).max() < SAME_CALIBRATION_M
    assert cals[0].T_cam_world_pos_err_mm is not None and cals[0].T_cam_world_pos_err_mm < 0.5


@pytest.mark.slow
def test_default_capture_records_fk_as_pose_source(tmp_path):
    out = tmp_path / "cap"
    r = _capture(tmp_path, out, 1)
    assert r.exit_code == 0, r.output
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert m.robot is not None and m.robot.pose_source == "fk" and m.robot.tf_child_frame is None


@pytest.mark.slow
@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("tf:world", "expected joints or tf:PARENT:CHILD"),
        ("odom:world:hand", "expected joints or tf:PARENT:CHILD"),
        ("tf:world:tool0", "TF lookup child frame 'tool0' is unknown; frames: "),
    ],
)
def test_bad_pose_source(tmp_path, source, message):
    out = tmp_path / "cap"
    r = _capture(tmp_path, out, 1, "--pose-source", source, "--timeout", "1")
    assert r.exit_code == 1
    assert message in r.output.replace("\n", " ")
    assert not (out / "capture.json").exists()
