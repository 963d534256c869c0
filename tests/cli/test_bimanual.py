"""`exocal bimanual` on synthetic image folders: composition, raiden direction, partial boards, bad stations."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from board_images import write_intrinsics
from station_scenes import STATION, edited_station, make_folder, truth_cam_in_base
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.geometry import se3

POS_TOL_MM = 3.0
ROT_TOL_DEG = 0.3
runner = CliRunner()


def run(*args: object) -> object:
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def both_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_folder(tmp_path_factory.mktemp("bim") / "both", n=3)


@pytest.mark.slow
def test_bimanual_places_right_base_in_left_base(both_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = run("bimanual", both_dir, "--station", STATION, "--intrinsics", write_intrinsics(tmp_path / "i.json"),
            "--out", out)  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "right base in left base (arm2)" in r.output
    res = json.loads((out / "bimanual.json").read_text())
    assert res["world"] == "arm2" and set(res["arms"]) == {"arm1", "arm2"}
    T_cam_in_left, T_cam_in_right = truth_cam_in_base("arm2"), truth_cam_in_base("arm1")
    truth = T_cam_in_left @ se3.invert(T_cam_in_right)
    T_rl = np.array(res["T_right_base_in_left_base"])
    pos_mm, rot_deg = se3.pose_error(T_rl, truth)
    assert pos_mm < 2 * POS_TOL_MM and rot_deg < 2 * ROT_TOL_DEG, (pos_mm, rot_deg)
    # boards side by side 0.15 m apart, left mount mirrored (board at -x of its base), right not (board at +x):
    # the right base is 0.17523 + 0.15 + 0.17523 m along the left base's -x (0.15 m without the mirror)
    assert T_rl[0, 3] == pytest.approx(-(2 * 0.17523 + 0.15), abs=0.01)
    rr = json.loads((out / "calibration_results.json").read_text())
    assert set(rr["cameras"]) == {"scene__arm1", "scene__arm2"} and rr["coordinate_frame"] == "arm2_arm_base"
    for arm in ("arm1", "arm2"):
        ext = rr["cameras"][f"scene__{arm}"]["extrinsics"]
        assert ext["reference_frame"] == f"{arm}_arm_base"
        np.testing.assert_allclose(ext["translation_vector"], np.array(res["arms"][arm]["T_cam_in_base"])[:3, 3])
    # raiden's field holds inv(T_right_base_in_left_base): it maps LEFT-base points into the RIGHT base
    M = np.array(rr["bimanual_transform"]["right_base_to_left_base"])
    np.testing.assert_allclose(M, se3.invert(T_rl), atol=1e-12)
    right_origin_in_left = T_rl @ [0.0, 0.0, 0.0, 1.0]
    np.testing.assert_allclose(M @ right_origin_in_left, [0, 0, 0, 1], atol=1e-9)
    assert {p.name for p in out.iterdir()} == {
        "bimanual.json", "calibration_results.json", "overlay_arm1.png", "overlay_arm2.png"
    }  # fmt: skip
    # on screen: the camera in the left base and the right base in the left base (a TF tree), the files written
    assert "scene_optical_frame in arm2_arm_base (T_child_in_parent):" in r.output
    assert "arm1_arm_base in arm2_arm_base (T_child_in_parent):" in r.output
    assert "xyz [m]        " + " ".join(f"{v:+.5f}" for v in T_rl[:3, 3]) in r.output
    listed = [ln.strip() for ln in r.output.split("wrote:")[1].splitlines() if ln.strip()]
    assert sorted(listed) == sorted(str(p) for p in out.iterdir())


@pytest.mark.slow
def test_missing_board_fails_unless_allow_partial(tmp_path: Path) -> None:
    only_right = make_folder(tmp_path / "only1", n=2, arms=("arm1",))
    intr = write_intrinsics(tmp_path / "i.json")
    out = tmp_path / "out"
    r = run("bimanual", only_right, "--station", STATION, "--intrinsics", intr, "--out", out)
    assert r.exit_code == 1 and "arm 'arm2'" in r.output and "2 frames read" in r.output
    assert "--allow-partial" in r.output and not out.exists()
    r = run("bimanual", only_right, "--station", STATION, "--intrinsics", intr, "--out", out, "--allow-partial")
    assert r.exit_code == 0, r.output
    res = json.loads((out / "bimanual.json").read_text())
    assert set(res["arms"]) == {"arm1"} and res["T_right_base_in_left_base"] is None
    assert any("arm 'arm2'" in w for w in res["warnings"])
    rr = json.loads((out / "calibration_results.json").read_text())
    assert set(rr["cameras"]) == {"scene__arm1"} and rr["bimanual_transform"] is None
    # the file's frame is the one its only camera is given in (the world, arm2's base, was not seen)
    assert rr["coordinate_frame"] == rr["cameras"]["scene__arm1"]["extrinsics"]["reference_frame"] == "arm1_arm_base"
    assert not (out / "overlay_arm2.png").exists()
    # an earlier run's files that this one does not write are removed (a pool-pnp result, arm2's overlay)
    (out / "pool_pnp.json").write_text("{}")
    (out / "overlay_arm2.png").write_bytes(b"stale")
    r = run("bimanual", only_right, "--station", STATION, "--intrinsics", intr, "--out", out, "--allow-partial")
    assert r.exit_code == 0 and "removed" in r.output and "an earlier run's" in r.output, r.output
    assert sorted(p.name for p in out.iterdir()) == ["bimanual.json", "calibration_results.json", "overlay_arm1.png"]


@pytest.mark.slow
def test_allow_partial_with_the_hand_board_in_view_writes_arm1_only(tmp_path: Path) -> None:
    """The hand board shares arm2's ids (226..234): seen beside arm1's board it is not taken for arm2's."""
    folder = make_folder(tmp_path / "hand", n=2, arms=("arm1", "hand"))
    intr = write_intrinsics(tmp_path / "i.json")
    out = tmp_path / "out"
    r = run("bimanual", folder, "--station", STATION, "--intrinsics", intr, "--out", out)
    assert r.exit_code == 1 and "arm 'arm2'" in r.output and "do not fit its layout" in r.output
    assert not out.exists()
    r = run("bimanual", folder, "--station", STATION, "--intrinsics", intr, "--out", out, "--allow-partial")
    assert r.exit_code == 0, r.output
    res = json.loads((out / "bimanual.json").read_text())
    assert set(res["arms"]) == {"arm1"} and res["T_right_base_in_left_base"] is None
    assert any("arm 'arm2'" in w and "do not fit its layout" in w for w in res["warnings"])
    pos_mm, _ = se3.pose_error(np.array(res["arms"]["arm1"]["T_cam_in_base"]), truth_cam_in_base("arm1"))
    assert pos_mm < POS_TOL_MM
    assert not (out / "overlay_arm2.png").exists()


def test_no_board_at_all_fails_even_with_allow_partial(tmp_path: Path) -> None:
    empty = make_folder(tmp_path / "none", n=2, arms=())
    out = tmp_path / "out"
    r = run("bimanual", empty, "--station", STATION, "--intrinsics", write_intrinsics(tmp_path / "i.json"),
            "--out", out, "--allow-partial")  # fmt: skip
    assert r.exit_code == 1 and "arm1" in r.output and "arm2" in r.output and not out.exists()


@pytest.mark.slow
def test_station_must_have_a_left_and_a_right_arm(both_dir: Path, tmp_path: Path) -> None:
    st = edited_station(tmp_path, lambda s: s["arms"][0].update(side="left"))
    out = tmp_path / "out"
    r = run("bimanual", both_dir, "--station", st, "--intrinsics",
            write_intrinsics(tmp_path / "i.json"), "--out", out)  # fmt: skip
    assert r.exit_code == 1 and "one with side 'left' and one with side 'right'" in r.output and not out.exists()


@pytest.mark.slow
def test_overlapping_ids_refused_before_any_frame(both_dir: Path, tmp_path: Path) -> None:
    st = edited_station(tmp_path, lambda s: s["arms"][1].update(board="coarse-3x3-arm1"))
    out = tmp_path / "out"
    r = run("bimanual", both_dir, "--station", st, "--intrinsics",
            write_intrinsics(tmp_path / "i.json"), "--out", out)  # fmt: skip
    assert r.exit_code == 1 and "217..225" in r.output and "arm1" in r.output and "arm2" in r.output
    assert not out.exists()
