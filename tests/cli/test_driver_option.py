"""`--driver follow-joint-trajectory` on drive-poses and capture, against the simulated controller."""

from __future__ import annotations

import pytest
from sim_cli import FAST, first_poses
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.schema import CaptureManifest
from exocal.schema import json_io as io

runner = CliRunner()
FJT = ["--driver", "follow-joint-trajectory"]


@pytest.mark.slow
@pytest.mark.parametrize("protocol", ["ros2", "ros1"])
def test_drive_poses_with_trajectory_goals(tmp_path, protocol):
    args = ["drive-poses", str(first_poses(tmp_path, 2)), "--sim", "--auto", *FAST, *FJT, "--action-protocol", protocol]
    r = runner.invoke(app, [*args, "--action", "/arm/follow_joint_trajectory"])
    assert r.exit_code == 0, r.output
    assert f"FollowJointTrajectory goals to /arm/follow_joint_trajectory ({protocol})" in r.output
    assert "done: 2 moves, 2 commands" in r.output  # one goal per pose


@pytest.mark.slow
def test_capture_with_trajectory_goals_and_tf_poses(tmp_path):
    out = tmp_path / "cap"
    args = ["capture", "--out", str(out), "--poses", str(first_poses(tmp_path, 3)), "--camera", "sim:0.25", "--sim"]
    r = runner.invoke(app, [*args, "--auto", *FAST, *FJT, "--pose-source", "tf:world:panda_hand"])
    assert r.exit_code == 0, r.output
    m = io.load_model(CaptureManifest, out / "capture.json")
    assert len(m.frames) == 3 and m.robot is not None and m.robot.pose_source == "tf"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--driver", "moveit"], "--driver 'moveit': expected one of gello, follow-joint-trajectory"),
        ([*FJT, "--action-protocol", "ros3"], "--action-protocol 'ros3': expected ros2 or ros1"),
    ],
)
def test_bad_driver_options(tmp_path, extra, message):
    r = runner.invoke(app, ["drive-poses", str(first_poses(tmp_path, 1)), "--sim", "--auto", *extra])
    assert r.exit_code == 1
    assert message in r.output
