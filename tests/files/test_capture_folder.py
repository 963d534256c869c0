"""capture_io: every bad capture folder gives a one-line InputFileError naming the file and field."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import synth

from exocal.errors import InputFileError
from exocal.files.capture_folder import load_capture, read_image
from exocal.geometry import kinematics

Q_PANDA = [
    [0.0, -0.5, 0.0, -2.2, 0.0, 1.9, 0.8],
    [0.3, -0.3, 0.1, -2.0, 0.1, 1.8, 0.5],
    [-0.2, -0.6, 0.0, -2.3, 0.0, 2.0, 1.0],
]


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("cap") / "base"
    synth.write_capture(folder, synth.make_scene(np.random.default_rng(0), 3))
    return folder


@pytest.fixture
def cap(base: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "capture"
    shutil.copytree(base, dst)
    return dst


def _error(folder: Path) -> str:
    with pytest.raises(InputFileError) as exc:
        load_capture(folder)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_loads_a_good_capture(cap: Path) -> None:
    c = load_capture(cap)
    assert c.board.name == "even-larger-4x4" and c.manifest.mode == "eye_to_hand"
    assert len(c.image_paths) == len(c.T_hand_in_world) == 3 and all(p.is_file() for p in c.image_paths)
    assert c.image_names() == ["frames/000.png", "frames/001.png", "frames/002.png"]
    assert c.manifest_path == cap / "capture.json"
    assert c.ground_truth is not None and c.ground_truth.mode == "eye_to_hand"
    img = read_image(c.image_paths[0], synth.SIZE)
    assert img.shape == (synth.SIZE[1], synth.SIZE[0], 3)


def test_missing_folder(tmp_path: Path) -> None:
    msg = _error(tmp_path / "nope")
    assert str(tmp_path / "nope") in msg and "capture folder not found" in msg


def test_missing_manifest(cap: Path) -> None:
    (cap / "capture.json").unlink()
    assert _error(cap) == f"{cap / 'capture.json'}: file not found"


def test_invalid_json(cap: Path) -> None:
    (cap / "capture.json").write_text('{"format": "exocal.capture/1",\n "mode": }')
    msg = _error(cap)
    assert msg.startswith(f"{cap / 'capture.json'}: invalid JSON at line 2")


def test_schema_error_names_the_field(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: m.update(mode="sideways"))
    msg = _error(cap)
    assert "capture.json" in msg and "not a valid CaptureManifest" in msg and "field 'mode'" in msg


def test_schema_error_nested_field_path(cap: Path) -> None:
    def bad(m: dict) -> None:
        m["frames"][1]["T_hand_in_world"][0][0] = 2.0  # not a rotation

    synth.edit_manifest(cap, bad)
    msg = _error(cap)
    assert "field 'frames.1.T_hand_in_world'" in msg and "rigid transform" in msg


def test_missing_image_file(cap: Path) -> None:
    (cap / "frames" / "002.png").unlink()
    msg = _error(cap)
    assert msg.startswith(f"{cap / 'capture.json'}: field 'frames.2.image': image file")
    assert "002.png not found" in msg


def test_unknown_board(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: m.update(board="no-such-board"))
    msg = _error(cap)
    assert "field 'board'" in msg and "unknown board 'no-such-board'" in msg and "even-larger-4x4" in msg


def test_inline_board_spec(cap: Path) -> None:
    spec = {"dictionary": "DICT_6X6_250", "markers_x": 2, "markers_y": 2, "marker_length_m": 0.03,
            "marker_separation_m": 0.003, "ids": [0, 1, 2, 3]}  # fmt: skip
    synth.edit_manifest(cap, lambda m: m.update(board=spec))
    assert load_capture(cap).board.ids == [0, 1, 2, 3]
    synth.edit_manifest(
        cap, lambda m: m.update(board={**spec, "ids": [0, 1, 2]})
    )  # valid JSON schema, inconsistent board
    msg = _error(cap)
    assert msg.startswith(f"{cap / 'capture.json'}: field 'board': ") and "2x2 grid needs 4 ids, got 3" in msg


def test_no_frames(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: m.update(frames=[]))
    assert "field 'frames': expected at least 3 frames, got none" in _error(cap)


def test_frame_with_neither_pose_nor_joints(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: m["frames"][1].pop("T_hand_in_world"))
    assert _error(cap) == (
        f"{cap / 'capture.json'}: field 'frames.1': expected T_hand_in_world or joint_positions, got neither"
    )


def _joints_only(m: dict, robot: str | None) -> None:
    for fr, q in zip(m["frames"], Q_PANDA, strict=True):
        fr.pop("T_hand_in_world")
        fr["joint_positions"] = q
    if robot is not None:
        m["robot"] = {"model": robot}


def test_joint_only_frames_use_forward_kinematics(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: _joints_only(m, "panda"))
    c = load_capture(cap)
    fk = kinematics.get_robot_model("panda")
    for T, q in zip(c.T_hand_in_world, Q_PANDA, strict=True):
        np.testing.assert_allclose(T, fk.T_hand_in_world(q), atol=1e-12)
    # a frame that has both keeps its measured T_hand_in_world
    T_meas = np.eye(4)
    T_meas[:3, 3] = [0.4, 0.1, 0.5]
    synth.edit_manifest(cap, lambda m: m["frames"][0].update(T_hand_in_world=T_meas.tolist()))
    np.testing.assert_array_equal(load_capture(cap).T_hand_in_world[0], T_meas)


def test_joint_only_frames_need_a_robot(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: _joints_only(m, None))
    assert "field 'robot': frames give only joint_positions" in _error(cap)


def test_unknown_robot_model(cap: Path) -> None:
    synth.edit_manifest(cap, lambda m: _joints_only(m, "ur5"))
    msg = _error(cap)
    assert "field 'robot.model': unknown robot model 'ur5'" in msg and "panda" in msg and "fr3" in msg


def test_wrong_joint_count(cap: Path) -> None:
    def bad(m: dict) -> None:
        _joints_only(m, "panda")
        m["frames"][2]["joint_positions"] = [0.0] * 6

    synth.edit_manifest(cap, bad)
    msg = _error(cap)
    assert "field 'frames.2.joint_positions'" in msg and "expected 7 joints" in msg and "got 6" in msg


def test_read_image_wrong_size_and_unreadable(cap: Path) -> None:
    path = cap / "frames" / "000.png"
    with pytest.raises(InputFileError) as exc:
        read_image(path, (1280, 720))
    assert str(exc.value) == f"{path}: image is 1920x1080 but capture.json camera.image_size says 1280x720"
    (cap / "frames" / "001.png").write_bytes(b"not a png")
    with pytest.raises(InputFileError, match="cannot read image"):
        read_image(cap / "frames" / "001.png", synth.SIZE)


def test_robot_poses_in_millimetres_are_refused_naming_the_frames() -> None:
    from exocal.files.capture_folder import check_reach

    T = np.eye(4)
    metres = [T.copy() for _ in range(6)]
    for k, Tk in enumerate(metres):
        Tk[:3, 3] = [0.5 + 0.05 * k, 0.1, 0.4]
    check_reach(metres, Path("capture.json"))  # an arm's reach: fine
    mm = [Tk.copy() for Tk in metres]
    for Tk in mm:
        Tk[:3, 3] *= 1000.0
    with pytest.raises(InputFileError, match=r"the robot poses put the hand \d+-\d+ m from the base: expected metres"):
        check_reach(mm, Path("capture.json"))
    one = [*metres[:3], mm[3], *metres[4:]]
    with pytest.raises(
        InputFileError, match=r"T_hand_in_world of frames\.3 \(\d+ m\) is beyond 50 m \(the others: 0\.\d+ m\)"
    ):
        check_reach(one, Path("capture.json"))
