"""`exocal pool-pnp` on small synthetic image folders, bad inputs, and the live panel with injected keys."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from board_images import SIZE, synthetic_image, write_intrinsics
from result_samples import quat_xyzw
from station_scenes import (
    POS_TOL_MM,
    ROT_TOL_DEG,
    STATION,
    T_ARM1_BOARD_IN_CAM,
    edited_station,
    make_folder,
    truth_cam_in_base,
    views,
)
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.geometry import se3

runner = CliRunner()


@pytest.fixture(scope="module")
def frames_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_folder(tmp_path_factory.mktemp("frames") / "both")


def run(*args: object) -> object:
    return runner.invoke(app, [str(a) for a in args])


def test_pool_pnp_on_a_folder_writes_all_outputs(frames_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    intr = write_intrinsics(tmp_path / "intr.json")
    r = run("pool-pnp", frames_dir, "--station", STATION, "--arm", "arm2", "--intrinsics", intr, "--out", out,
            "--top-k", "3", "--camera-name", "cam0")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "frames seen / detected / used" in r.output and "4 / 4 / 3" in r.output
    res = json.loads((out / "pool_pnp.json").read_text())
    T = np.array(res["T_cam_in_base"])
    pos_mm, rot_deg = se3.pose_error(T, truth_cam_in_base("arm2"))
    assert pos_mm < POS_TOL_MM and rot_deg < ROT_TOL_DEG, (pos_mm, rot_deg)
    assert res["mirror_x"] is True and res["T_board_in_base"][0][3] == pytest.approx(-0.17523)
    assert res["n_frames_used"] == 3 and len(res["frames_used"]) == 3 and res["arm"] == "arm2"
    assert res["uncertainty"]["pos_mm"] > 0 and res["T_cam_in_base_pos_err_mm"] is None
    # these synthetic frames are sharp: the photometric fit finds no blur to undo and the mean image's corners stay
    assert res["pooling_method"] == "mean_image" and "corners of the mean image" in r.output
    rr = json.loads((out / "calibration_results.json").read_text())
    cam = rr["cameras"]["cam0"]
    assert cam["extrinsics"]["reference_frame"] == "arm2_arm_base" and cam["num_poses_used"] == 3
    np.testing.assert_allclose(cam["extrinsics"]["rotation_matrix"], T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(cam["extrinsics"]["translation_vector"], T[:3, 3], atol=1e-12)
    assert rr["bimanual_transform"] is None and cam["intrinsics"]["image_size"] == list(SIZE)
    overlay = cv2.imread(str(out / "overlay_arm2.png"))
    assert overlay is not None and overlay.shape[1] == SIZE[0] and overlay.shape[0] > SIZE[1]  # the banner on top
    assert "overlay_arm2.png: PASS: left arm 'arm2': 9/9 markers" in " ".join(r.output.split())
    assert sorted(p.name for p in out.iterdir()) == ["calibration_results.json", "overlay_arm2.png", "pool_pnp.json"]
    # the answer on screen, below the table: the pose with its frames, then every file written
    assert "cam0_optical_frame in arm2_arm_base (T_child_in_parent):" in r.output
    assert "xyz [m]        " + " ".join(f"{v:+.5f}" for v in T[:3, 3]) in r.output
    assert "quat xyzw      " + " ".join(f"{v:+.6f}" for v in quat_xyzw(T[:3, :3])) in r.output
    listed = [ln.strip() for ln in r.output.split("wrote:")[1].splitlines() if ln.strip()]
    assert sorted(listed) == sorted(str(p) for p in out.iterdir())


def test_pooling_choice_is_honoured_and_checked(frames_dir: Path, tmp_path: Path) -> None:
    intr = write_intrinsics(tmp_path / "intr.json")
    out = tmp_path / "union"
    r = run("pool-pnp", frames_dir, "--station", STATION, "--arm", "arm1", "--intrinsics", intr, "--out", out,
            "--pooling", "corner_union")  # fmt: skip
    assert r.exit_code == 0, r.output
    res = json.loads((out / "pool_pnp.json").read_text())
    assert res["pooling_method"] == "corner_union" and "corner union" in r.output
    pos_mm, _ = se3.pose_error(np.array(res["T_cam_in_base"]), truth_cam_in_base("arm1"))
    assert pos_mm < POS_TOL_MM
    bad = tmp_path / "bad"
    r = run("pool-pnp", frames_dir, "--station", STATION, "--arm", "arm1", "--intrinsics", intr, "--out", bad,
            "--pooling", "magic")  # fmt: skip
    assert r.exit_code == 1 and "--pooling" in r.output and "photometric, mean_image, corner_union" in r.output
    assert not bad.exists()


def test_unknown_arm_lists_valid_ones(frames_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    r = run("pool-pnp", frames_dir, "--station", STATION, "--arm", "arm9", "--intrinsics",
            write_intrinsics(tmp_path / "i.json"), "--out", out)  # fmt: skip
    assert r.exit_code == 1 and "unknown arm 'arm9'" in r.output and "arm1, arm2" in r.output
    assert not out.exists()


def test_overlapping_station_ids_refused(frames_dir: Path, tmp_path: Path) -> None:
    st = edited_station(tmp_path, lambda s: s["arms"][0].update(board="even-larger-4x4"))
    out = tmp_path / "out"
    r = run("pool-pnp", frames_dir, "--station", st, "--arm", "arm1", "--intrinsics",
            write_intrinsics(tmp_path / "i.json"), "--out", out)  # fmt: skip
    assert r.exit_code == 1, r.output
    assert "even-larger-4x4" in r.output and "coarse-3x3-arm2" in r.output and "226..234" in r.output
    assert not out.exists()


def test_no_frame_with_the_board_says_how_many_were_read(tmp_path: Path) -> None:
    only_arm1 = make_folder(tmp_path / "only1", n=3, arms=("arm1",))
    out = tmp_path / "out"
    r = run("pool-pnp", only_arm1, "--station", STATION, "--arm", "arm2", "--intrinsics",
            write_intrinsics(tmp_path / "i.json"), "--out", out)  # fmt: skip
    assert r.exit_code == 1 and "arm 'arm2'" in r.output and "any of the 3 frames read" in r.output
    assert not out.exists()


def test_intrinsics_of_another_image_size(frames_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    intr = write_intrinsics(tmp_path / "i720.json", size=(1280, 720))
    r = run("pool-pnp", frames_dir, "--station", STATION, "--arm", "arm1", "--intrinsics", intr, "--out", out)
    assert r.exit_code == 1 and "intrinsics are for 1280x720 images but frame '000.png' is 800x600" in r.output
    assert not out.exists()


def test_missing_source_and_missing_intrinsics(frames_dir: Path, tmp_path: Path) -> None:
    r = run("pool-pnp", "--station", STATION, "--arm", "arm1", "--out", tmp_path / "o")
    assert r.exit_code == 1 and "SOURCE" in r.output
    r = run("pool-pnp", frames_dir, "--station", STATION, "--arm", "arm1", "--out", tmp_path / "o")
    assert r.exit_code == 1 and "pass --intrinsics" in r.output
    assert not (tmp_path / "o").exists()


class FakeCamera:
    """A live camera cycling over synthetic frames of both boards."""

    name = "fake"
    image_size = SIZE

    def __init__(self) -> None:
        self.rng = np.random.default_rng(5)
        self.grabs = 0

    def grab(self) -> np.ndarray:
        self.grabs += 1
        return synthetic_image(views(), self.rng)

    def intrinsics_hint(self) -> None:
        return None

    def close(self) -> None:
        pass


@pytest.fixture
def fake_live(monkeypatch: pytest.MonkeyPatch) -> FakeCamera:
    from exocal.camera import sources

    cam = FakeCamera()
    monkeypatch.setattr(sources, "open_source", lambda spec: sources.CameraSource(cam))
    return cam


@pytest.mark.slow
def test_live_panel_pools_after_c_and_saves_on_y(fake_live: FakeCamera, tmp_path: Path) -> None:
    out = tmp_path / "live"
    intr = write_intrinsics(tmp_path / "i.json")
    # stdin is not a terminal: one key per frame; '.' = no key; end of input = q
    keys = "..c...y"
    r = runner.invoke(app, ["pool-pnp", "opencv:0", "--station", str(STATION), "--arm", "arm1",
                            "--intrinsics", str(intr), "--out", str(out)], input=keys)  # fmt: skip
    assert r.exit_code == 0, r.output
    res = json.loads((out / "pool_pnp.json").read_text())
    # pooling starts with the frame of 'c' (3rd) and the save happens on the 7th frame: 5 pooled frames
    assert res["n_frames_seen"] == 5 and res["n_frames_detected"] == 5
    pos_mm, _ = se3.pose_error(np.array(res["T_cam_in_base"]), truth_cam_in_base("arm1"))
    assert pos_mm < POS_TOL_MM
    assert fake_live.grabs == 8  # the 8th frame read hit the end of input -> q


def test_live_quit_without_save_writes_nothing(fake_live: FakeCamera, tmp_path: Path) -> None:
    out = tmp_path / "live"
    r = runner.invoke(app, ["pool-pnp", "opencv:0", "--station", str(STATION), "--arm", "arm1", "--intrinsics",
                            str(write_intrinsics(tmp_path / "i.json")), "--out", str(out)], input="y.q")  # fmt: skip
    assert r.exit_code == 0, r.output
    assert "nothing written" in r.output and not out.exists()


#: A small ChArUco base board (5x5 squares of 20 mm, ids 0..11) for the synthetic 800x600 view.
CHARUCO_BASE = {
    "kind": "charuco", "name": "charuco-base", "dictionary": "DICT_6X6_250", "squares_x": 5, "squares_y": 5,
    "square_length_m": 0.02, "marker_length_m": 0.015,
}  # fmt: skip


@pytest.mark.slow
def test_pool_pnp_with_a_charuco_base_board(tmp_path: Path) -> None:
    from exocal.schema import BoardSpec

    spec = BoardSpec.model_validate(CHARUCO_BASE)
    rng = np.random.default_rng(3)
    frames = tmp_path / "frames"
    frames.mkdir()
    for i in range(4):
        cv2.imwrite(str(frames / f"{i:03d}.png"), synthetic_image([(spec, T_ARM1_BOARD_IN_CAM)], rng))
    station = edited_station(tmp_path, lambda st: st["arms"][0].update(board=CHARUCO_BASE))
    intr = write_intrinsics(tmp_path / "intr.json")
    out = tmp_path / "out"
    r = run("pool-pnp", frames, "--station", station, "--arm", "arm1", "--intrinsics", intr, "--out", out)
    assert r.exit_code == 0, r.output
    assert "4 / 4 / 4" in r.output
    res = json.loads((out / "pool_pnp.json").read_text())
    pos_mm, rot_deg = se3.pose_error(np.array(res["T_cam_in_base"]), truth_cam_in_base("arm1"))
    assert pos_mm < POS_TOL_MM and rot_deg < ROT_TOL_DEG, (pos_mm, rot_deg)
    assert res["pooling_method"] in ("mean_image", "photometric") and (out / "overlay_arm1.png").is_file()
