"""`exocal export` via CliRunner: atomic files, the pose on screen, one-line errors, nothing half-written."""

from __future__ import annotations

import json
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import result_samples
from typer.testing import CliRunner

from exocal.cli.app import app

runner = CliRunner()


def _write(tmp_path: Path, res: object, name: str) -> Path:
    p = tmp_path / name
    p.write_text(res.model_dump_json(indent=2))  # type: ignore[attr-defined]
    return p


def test_export_urdf_with_frames_and_link_convention(tmp_path: Path) -> None:
    res = result_samples.calibration(np.random.default_rng(0))
    src = _write(tmp_path, res, "calibration.json")
    out = tmp_path / "ros" / "camera.urdf"
    r = runner.invoke(app, ["export", str(src), "--to", "urdf", "--out", str(out), "--parent", "panda_link0",
                            "--child", "scene_link", "--child-convention", "link"])  # fmt: skip
    assert r.exit_code == 0, r.output
    j = ET.fromstring(out.read_text()).find("joint")
    assert j is not None and j.find("parent").get("link") == "panda_link0"  # type: ignore[union-attr]
    assert j.find("child").get("link") == "scene_link"  # type: ignore[union-attr]
    assert "scene_link in panda_link0" in r.output and "xyz [m]" in r.output and "quat xyzw" in r.output
    assert "rpy [deg]" in r.output and str(out) in r.output
    K = np.asarray(res.K)
    said = " ".join(r.output.split())  # the intrinsics the pose holds with, for the camera driver
    assert f"with the intrinsics of {src}: fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f}" in said
    assert [p.name for p in out.parent.iterdir()] == ["camera.urdf"]  # no temp file left


def test_export_json_of_pool_pnp_prints_the_numbers(tmp_path: Path) -> None:
    res = result_samples.pool(np.random.default_rng(1))
    src = _write(tmp_path, res, "pool_pnp.json")
    out = tmp_path / "t.json"
    r = runner.invoke(app, ["export", str(src), "--to", "json", "--out", str(out)])
    assert r.exit_code == 0, r.output
    t = json.loads(out.read_text())["transforms"][0]
    assert (t["parent"], t["child"]) == ("arm2_arm_base", "scene_optical_frame")
    xyz = np.asarray(res.T_cam_in_base)[:3, 3]
    assert " ".join(f"{v:+.5f}" for v in xyz) in r.output
    assert "with the intrinsics of" not in r.output  # pool-pnp solves with the given intrinsics: nothing to say


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["--to", "tf"], "--to 'tf': expected one of static-tf, ros2-launch, urdf, easy-handeye, json"),
        (["--to", "urdf", "--child-convention", "ros"], "--child-convention 'ros': expected one of optical, link"),
        (["--to", "urdf", "--child", "a b"], "frame name 'a b'"),
    ],
)
def test_bad_options_are_one_line_errors_and_write_nothing(tmp_path: Path, args: list[str], expect: str) -> None:
    src = _write(tmp_path, result_samples.pool(np.random.default_rng(2)), "pool_pnp.json")
    out = tmp_path / "out.urdf"
    r = runner.invoke(app, ["export", str(src), "--out", str(out), *args])
    assert r.exit_code == 1
    err = [ln for ln in r.output.splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and expect in err[0], r.output
    assert not out.exists()


def test_out_folder_and_wrong_input_are_refused(tmp_path: Path) -> None:
    src = _write(tmp_path, result_samples.pool(np.random.default_rng(3)), "pool_pnp.json")
    r = runner.invoke(app, ["export", str(src), "--to", "urdf", "--out", str(tmp_path)])
    assert r.exit_code == 1 and "is a folder; expected a file name" in r.output
    station = tmp_path / "station.json"
    station.write_text(Path("examples/station_single.json").read_text())
    r = runner.invoke(app, ["export", str(station), "--to", "urdf", "--out", str(tmp_path / "x.urdf")])
    assert r.exit_code == 1 and "not an exocal result" in r.output and not (tmp_path / "x.urdf").exists()


def test_existing_output_is_replaced_whole(tmp_path: Path) -> None:
    src = _write(tmp_path, result_samples.bimanual(np.random.default_rng(4)), "bimanual.json")
    out = tmp_path / "tf.sh"
    out.write_text("old")
    r = runner.invoke(app, ["export", str(src), "--to", "static-tf", "--out", str(out)])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert text.count("static_transform_publisher") == 2 and "old" not in text
    assert "arm1_arm_base in arm2_arm_base" in r.output
    assert f"{out}: replaced the earlier file" in r.output  # said, not silent
    fresh = tmp_path / "new.sh"
    r = runner.invoke(app, ["export", str(src), "--to", "static-tf", "--out", str(fresh)])
    assert r.exit_code == 0 and "replaced" not in r.output
    assert os.access(fresh, os.X_OK) and fresh.read_text().startswith("#!")  # a script it says it is


def test_out_under_a_file_is_refused_before_loading(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = runner.invoke(app, ["export", str(tmp_path / "missing.json"), "--to", "json", "--out", str(blocker / "t.json")])
    assert r.exit_code == 1 and f"--out {blocker / 't.json'}" in r.output and "exists and is not a folder" in r.output


def test_a_result_without_its_format_field_is_read_as_the_one_format_it_fits(tmp_path: Path) -> None:
    """`format` is optional in the schemas (it has a default): a file written without it still exports."""
    data = json.loads(result_samples.pool(np.random.default_rng(2)).model_dump_json())
    del data["format"]
    src = tmp_path / "pool_pnp.json"
    src.write_text(json.dumps(data))
    r = runner.invoke(app, ["export", str(src), "--to", "json", "--out", str(tmp_path / "t.json")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "t.json").read_text())["transforms"][0]["parent"] == "arm2_arm_base"
