"""`exocal verify` of base-board results (pool_pnp.json, bimanual.json) on held-out image folders."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from board_images import write_intrinsics
from station_scenes import STATION, make_folder
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.geometry import se3

runner = CliRunner()
MOVED_MM = 5.0


def _run(*args: object):  # type: ignore[no-untyped-def]
    return runner.invoke(app, [str(a) for a in args])


def _pool(tmp_path: Path, arm: str = "arm1") -> Path:
    fit = make_folder(tmp_path / "fit", n=4, seed=1)
    out = tmp_path / "pool"
    r = _run("pool-pnp", fit, "--station", STATION, "--arm", arm, "--intrinsics", write_intrinsics(tmp_path / "i.json"),
             "--out", out, "--top-k", "3")  # fmt: skip
    assert r.exit_code == 0, r.output
    return out / "pool_pnp.json"


@pytest.fixture(scope="module")
def pool(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One pool-pnp result (arm1) that the tests below only read."""
    return _pool(tmp_path_factory.mktemp("verify_pool"))


@pytest.mark.slow
def test_pool_result_passes_on_held_out_frames_and_fails_when_moved(pool: Path, tmp_path: Path) -> None:
    held = make_folder(tmp_path / "held", n=3, seed=7)
    r = _run("verify", pool, held, "--out", tmp_path / "v_ok")
    assert r.exit_code == 0, r.output
    v = json.loads((tmp_path / "v_ok" / "verify.json").read_text())
    assert v["passed"] and v["n_frames"] == 3 and v["rms_px"] < 1.0

    data = json.loads(pool.read_text())
    T = np.array(data["T_cam_in_base"])
    data["T_cam_in_base"] = (T @ se3.make_T(np.eye(3), [MOVED_MM / 1000.0, 0.0, 0.0])).tolist()  # camera moved 5 mm
    moved = tmp_path / "moved.json"
    moved.write_text(json.dumps(data))
    r = _run("verify", moved, held, "--out", tmp_path / "v_bad")
    assert r.exit_code == 1
    v = json.loads((tmp_path / "v_bad" / "verify.json").read_text())
    assert not v["passed"] and v["n_failed"] == 3
    assert all(f["err_mm"] > 0.8 * MOVED_MM for f in v["frames"])


@pytest.mark.slow
def test_the_pool_result_keeps_its_whole_board_and_a_name_only_file_still_verifies(pool: Path, tmp_path: Path) -> None:
    """verify checks with the board the pool was solved with (a board file's geometry, not a preset's by name)."""
    from exocal import boards
    from exocal.baseboard.station import load_station

    data = json.loads(pool.read_text())
    assert data["board"] == json.loads(load_station(STATION).arm("arm1").board.model_dump_json())
    held = make_folder(tmp_path / "held", n=2, seed=8)
    data["board"] = data["board"]["name"]  # as written before: the preset's name only
    assert boards.load_board(data["board"]) == load_station(STATION).arm("arm1").board
    older = tmp_path / "older.json"
    older.write_text(json.dumps(data))
    r = _run("verify", older, held, "--out", tmp_path / "v")
    assert r.exit_code == 0, r.output


@pytest.mark.slow
def test_bimanual_result_verifies_each_arm(tmp_path: Path) -> None:
    fit = make_folder(tmp_path / "fit", n=4, seed=2)
    out = tmp_path / "bm"
    r = _run("bimanual", fit, "--station", STATION, "--intrinsics", write_intrinsics(tmp_path / "i.json"), "--out", out,
             "--top-k", "3")  # fmt: skip
    assert r.exit_code == 0, r.output
    held = make_folder(tmp_path / "held", n=2, seed=9)
    r = _run("verify", out / "bimanual.json", held, "--out", tmp_path / "v")
    assert r.exit_code == 0, r.output
    assert "mujoco_overlay_check" not in r.output  # no robot in a base board's scene: no picture of one to skip
    for arm in ("arm1", "arm2"):
        v = json.loads((tmp_path / "v" / arm / "verify.json").read_text())
        assert v["passed"] and v["n_frames"] == 2


@pytest.mark.slow
def test_held_out_folder_without_images_is_a_clear_error(pool: Path, tmp_path: Path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    r = _run("verify", pool, empty, "--out", tmp_path / "v")
    assert r.exit_code == 1
    assert "no images" in r.output and not (tmp_path / "v").exists()


@pytest.mark.slow
def test_held_out_images_of_another_size_name_the_result_not_a_capture_json(pool: Path, tmp_path: Path) -> None:
    import cv2

    held = make_folder(tmp_path / "held", n=1, seed=3)
    first = sorted(p for p in (held / "frames" if (held / "frames").is_dir() else held).iterdir())[0]
    cv2.imwrite(str(first), cv2.resize(cv2.imread(str(first)), (400, 300)))
    r = _run("verify", pool, held, "--out", tmp_path / "v")
    msg = r.output.replace("\n", " ")
    assert r.exit_code == 1 and "image is 400x300 but the verified result's image_size says 800x600" in msg
    assert "capture.json" not in msg and not (tmp_path / "v").exists()


def test_a_wrist_verify_of_a_pool_result_is_refused_not_ignored(tmp_path: Path) -> None:
    pool = tmp_path / "pool_pnp.json"
    pool.write_text(json.dumps({"format": "exocal.pool_pnp/1"}))
    r = _run("verify", pool, tmp_path, "--out", tmp_path / "v", "--station", STATION, "--arm", "arm1")
    msg = r.output.replace("\n", " ")
    assert r.exit_code == 1 and "--station / --arm: a wrist verify checks an eye_in_hand calibration.json" in msg
    assert "not the exocal.pool_pnp/1 result" in msg and not (tmp_path / "v").exists()
