"""`drive-poses --check`, `render-test --poses` and `render-test --viewer` (issue: catch lab mistakes)."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from exocal.cli.app import app

runner = CliRunner()
EXAMPLE = "examples/panda_calib_poses.json"


def _poses(tmp_path, poses):
    p = tmp_path / "poses.json"
    names = [f"panda_joint{i}" for i in range(1, 8)]
    p.write_text(json.dumps({"format": "exocal.poses/1", "robot": "panda", "joint_names": names, "poses": poses}))
    return p


def test_check_of_the_example_list_is_good_enough():
    r = runner.invoke(app, ["drive-poses", EXAMPLE, "--check"])
    assert r.exit_code == 0, r.output
    assert "20 / 20" in r.output and "good enough" in r.output


@pytest.mark.slow
def test_check_of_a_degenerate_list_fails_and_names_the_axis(tmp_path):
    base = json.loads(Path(EXAMPLE).read_text())["poses"][0]
    # only joint 7 turns: all rotations share one axis
    poses = [[*base[:6], base[6] + d] for d in np.linspace(-0.3, 0.3, 8)]
    r = runner.invoke(app, ["drive-poses", str(_poses(tmp_path, poses)), "--check"])
    assert r.exit_code == 1
    assert "not good enough" in r.output
    text = " ".join(r.output.split())
    assert "unconstrained: all rotations are about one axis (near the world" in text
    assert " deg" not in text.split("camera pose 1-sigma")[1].split("board-in-hand")[0]  # no meaningless sigma
    # render-test --poses names the same axis (its FK is MuJoCo's, not the DH model's)
    rt = runner.invoke(app, ["render-test", "--poses", str(_poses(tmp_path, poses)), "--out", str(tmp_path / "r.png")])
    axis = re.search(r"all rotations are about one axis \((near the world . axis, direction \[[^\]]*\])\)", text)
    assert axis is not None and axis.group(1) in " ".join(rt.output.split()), rt.output


def test_check_with_too_few_visible_poses(tmp_path):
    base = json.loads(Path(EXAMPLE).read_text())["poses"][:2]
    r = runner.invoke(app, ["drive-poses", str(_poses(tmp_path, base)), "--check"])
    assert r.exit_code == 1 and "need >= 3" in r.output


@pytest.mark.slow
def test_render_test_with_poses_prints_the_prediction(tmp_path):
    out = tmp_path / "rt.png"
    r = runner.invoke(app, ["render-test", "--poses", EXAMPLE, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.is_file() and "predicted calibration" in r.output and "camera pose 1-sigma" in r.output


def test_viewer_on_a_headless_machine_says_so(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    r = runner.invoke(app, ["render-test", "--viewer"])
    assert r.exit_code == 1
    assert "--viewer needs a display" in r.output
