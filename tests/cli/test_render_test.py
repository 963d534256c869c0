"""`exocal render-test` through typer's CliRunner."""

from __future__ import annotations

import json

import cv2
import pytest
from typer.testing import CliRunner

from exocal.cli.app import app

pytestmark = pytest.mark.slow
runner = CliRunner()


def test_render_test_writes_overlay_and_counts_markers(tmp_path):
    out = tmp_path / "rt.png"
    res = runner.invoke(app, ["render-test", "--pose-index", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "found 16/16 markers of even-larger-4x4" in text
    assert "median marker edge" in text and "PnP board pose vs ground truth" in text
    img = cv2.imread(str(out))
    assert img is not None and img.shape[1] == 1920 and img.shape[0] > 1080  # the verdict banner on top
    assert "(PASS)" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--pose-index", "99"], "--pose-index 99: "),
        (["--joints", "0,0,0"], "expected 7 joints"),
        (["--joints", "0,-0.5,0,0.2,0,1.9,0.8"], "panda_joint4 = 0.2000 rad is outside its limits"),
        (["--joints", "0,a,0,-2,0,1.9,0.8"], "'a' is not a number"),
        (["--board", "nope"], "unknown board 'nope'"),
        (["--robot-xml", "/nonexistent/arm.xml", "--hand-body", "hand"], "cannot load MJCF"),
        (["--hand-body", "link7"], "needs --robot-xml"),
        (["--joints", "0,-0.5,0,-2,0,1.9,0.8", "--pose-index", "1"], "either --joints or --pose-index"),
    ],
)
def test_render_test_bad_input(tmp_path, args, message):
    out = tmp_path / "rt.png"
    res = runner.invoke(app, ["render-test", *args, "--out", str(out)])
    assert res.exit_code == 1
    assert message in " ".join(res.output.split())
    assert not out.exists()


def test_render_test_warns_about_small_markers(tmp_path):
    board = tmp_path / "tiny.json"
    spec = {
        "format": "exocal.board/1",
        "name": "tiny",
        "dictionary": "DICT_6X6_250",
        "markers_x": 4,
        "markers_y": 4,
        "marker_length_m": 0.011,  # ~18 px in the default camera
        "marker_separation_m": 0.0011,
        "ids": list(range(16)),
    }
    board.write_text(json.dumps(spec))
    out = tmp_path / "tiny.png"
    res = runner.invoke(app, ["render-test", "--board", str(board), "--pose-index", "9", "--out", str(out)])
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "warning: markers are only" in text and "fail below ~20 px" in text
    assert out.is_file()


@pytest.mark.slow
def test_a_robot_description_without_its_joints_is_asked_for_them(tmp_path) -> None:
    from exocal.sim.yam import default_robot_xml

    r = CliRunner().invoke(app, ["render-test", "--robot-xml", str(default_robot_xml()), "--hand-body", "link_6",
                                 "--out", str(tmp_path / "r.png")])  # fmt: skip
    msg = " ".join(r.output.split())
    assert r.exit_code == 1 and "give its joints (--joints q1,...) or a pose list for it (--poses)" in msg
    assert (
        "the default pose list is the Panda's" in msg
        and "expected 6 joints" in msg
        and not (tmp_path / "r.png").exists()
    )


@pytest.mark.slow
def test_a_render_whose_board_is_not_found_exits_1(tmp_path) -> None:
    """A FAIL verdict is a failed check a script can gate on (the picture is still written to look at)."""
    out = tmp_path / "r.png"
    r = CliRunner().invoke(app, ["render-test", "--joints", "2.8,-0.5,0,-2.2,0,1.9,0.8", "--out", str(out)])
    assert r.exit_code == 1 and "found 0/16 markers" in r.output and "(FAIL)" in r.output and out.is_file()
