"""Station config: per-arm boards, T_board_in_base with mirror_x, id-overlap refusal, composition."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from exocal.baseboard.station import (
    StationError,
    T_board_in_base,
    T_cam_in_base,
    T_right_base_in_left_base,
    load_station,
    station_from_config,
)
from exocal.errors import ExocalError, InputFileError
from exocal.geometry import se3
from exocal.schema import ArmConfig, StationConfig

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "station_bimanual.json"
TOL = 1e-12


def _cfg(**over: object) -> dict:
    cfg = json.loads(EXAMPLE.read_text())
    cfg.update(over)
    return cfg


def test_example_station_loads_with_mirrored_arm2() -> None:
    st = load_station(EXAMPLE)
    assert list(st.arms) == ["arm1", "arm2"]
    left, right = st.left_right()
    assert (left.name, right.name) == ("arm2", "arm1")
    np.testing.assert_allclose(st.arms["arm1"].T_board_in_base[:3, 3], [0.17523, -0.0196, -0.0041], atol=TOL)
    # mirror_x negates x of board_in_base (and only x)
    np.testing.assert_allclose(st.arms["arm2"].T_board_in_base[:3, 3], [-0.17523, -0.0196, -0.0041], atol=TOL)
    np.testing.assert_allclose(st.arms["arm2"].T_board_in_base[:3, :3], np.eye(3), atol=TOL)
    assert st.arms["arm1"].board.ids[0] == 217 and st.arms["arm2"].board.ids[0] == 226


def test_rpy_is_extrinsic_xyz_and_mirror_keeps_rotation() -> None:
    arm = ArmConfig.model_validate(
        {"name": "a", "side": "left", "board": "coarse-3x3-arm2", "mirror_x": True,
         "board_in_base": {"xyz_m": [0.1, 0.2, 0.3], "rpy_rad": [0.3, -0.2, 1.1]}}
    )  # fmt: skip
    T = T_board_in_base(arm)
    Rz, Ry, Rx = (se3.rotvec_to_R(v) for v in ([0, 0, 1.1], [0, -0.2, 0], [0.3, 0, 0]))
    np.testing.assert_allclose(T[:3, :3], Rz @ Ry @ Rx, atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [-0.1, 0.2, 0.3], atol=TOL)


def test_unknown_arm_lists_valid_names() -> None:
    st = load_station(EXAMPLE)
    with pytest.raises(StationError, match=r"unknown arm 'arm3'.*arm1, arm2"):
        st.arm("arm3")


def test_overlapping_ids_refused_with_both_boards_and_ids() -> None:
    cfg = _cfg()
    cfg["arms"][0]["board"] = "even-larger-4x4"  # ids 226-241 overlap coarse-3x3-arm2 (226-234)
    with pytest.raises(StationError) as exc:
        station_from_config(StationConfig.model_validate(cfg), "st.json")
    msg = str(exc.value)
    assert "even-larger-4x4" in msg and "coarse-3x3-arm2" in msg and "226..234" in msg and "st.json" in msg


def test_world_must_name_an_arm_and_names_unique() -> None:
    with pytest.raises(StationError, match=r"'world' is 'nope'.*arm1, arm2"):
        station_from_config(StationConfig.model_validate(_cfg(world="nope")))
    cfg = _cfg()
    cfg["arms"][1]["name"] = "arm1"
    with pytest.raises(StationError, match="used twice"):
        station_from_config(StationConfig.model_validate(cfg))


def test_a_board_in_millimetres_is_refused() -> None:
    """board_in_base.xyz_m written in mm ([175.23, -19.6, -4.1]) put the arm 175 m away without a word."""
    cfg = _cfg()
    cfg["arms"][0]["board_in_base"]["xyz_m"] = [175.23, -19.6, -4.1]
    with pytest.raises(StationError) as exc:
        station_from_config(StationConfig.model_validate(cfg), "st.json")
    msg = str(exc.value)
    assert msg.startswith("st.json: arms[0] ('arm1') board_in_base.xyz_m [175.23, -19.6, -4.1] puts the board 176.4 m")
    assert "expected metres, at most 5 m (millimetres given?)" in msg


def test_board_angles_in_degrees_are_refused() -> None:
    """rpy_rad [0, 0, 90] (degrees) turned the board 90 rad (96 deg off a quarter turn) without a word."""
    cfg = _cfg()
    cfg["arms"][1]["board_in_base"]["rpy_rad"] = [0.0, 0.0, 90.0]
    with pytest.raises(StationError) as exc:
        station_from_config(StationConfig.model_validate(cfg), "st.json")
    assert str(exc.value).startswith(
        "st.json: arms[1] ('arm2') board_in_base.rpy_rad [0.0, 0.0, 90.0]: expected radians"
    )
    assert "(2 pi; degrees given?)" in str(exc.value)
    cfg["arms"][1]["board_in_base"]["rpy_rad"] = [0.0, 0.0, -3.14159]  # half a turn: fine
    assert station_from_config(StationConfig.model_validate(cfg)).arms["arm2"].name == "arm2"


@pytest.mark.parametrize("name", ["ur5e right", "2arm", "arm/1", ""])
def test_an_arm_name_that_cannot_name_a_ros_frame_is_refused(name: str) -> None:
    cfg = _cfg()
    cfg["arms"][0]["name"] = name
    with pytest.raises(StationError, match=rf"arms\[0\].name '{name}': expected letters, digits, '_' and '-'"):
        station_from_config(StationConfig.model_validate(cfg), "st.json")


def test_an_arm_name_with_a_hyphen_is_exported() -> None:
    from exocal.files import ros_export
    from exocal.files.result_frames import FrameTransform

    cfg = _cfg()
    cfg["arms"][0]["name"] = "ur5e-right"
    cfg["world"] = "arm2"
    st = station_from_config(StationConfig.model_validate(cfg))
    text = ros_export.render([FrameTransform("arm2_arm_base", "ur5e-right_arm_base", np.eye(4))], "urdf", "b.json")
    assert "ur5e-right" in st.arms and 'child link="ur5e-right_arm_base"' in text


def test_bimanual_needs_one_left_and_one_right() -> None:
    cfg = _cfg()
    cfg["arms"][0]["side"] = "left"
    st = station_from_config(StationConfig.model_validate(cfg))
    with pytest.raises(StationError, match=r"one with side 'left' and one with side 'right'.*arm1=left, arm2=left"):
        st.left_right()


def test_bad_station_file_is_one_line_error(tmp_path: Path) -> None:
    p = tmp_path / "st.json"
    p.write_text(json.dumps({"format": "exocal.station/1", "world": "a", "arms": []}))
    with pytest.raises(InputFileError, match="not a valid StationConfig: field 'arms'"):
        load_station(p)
    bad_board = _cfg()
    bad_board["arms"][0]["board"] = "no-such-board"
    p.write_text(json.dumps(bad_board))
    with pytest.raises(ExocalError, match=r"arms\[0\].*unknown board 'no-such-board'"):
        load_station(p)


def test_composition_recovers_the_right_base() -> None:
    rng = np.random.default_rng(3)
    T_left_in_world = se3.random_pose(rng, 0.5)
    T_right_in_world = se3.random_pose(rng, 0.5)
    T_cam_in_world = se3.random_pose(rng, 1.0)
    T_bl_in_base = se3.random_pose(rng, 0.2)
    T_br_in_base = se3.random_pose(rng, 0.2)
    # what PnP would see of each board
    T_bl_in_cam = se3.invert(T_cam_in_world) @ T_left_in_world @ T_bl_in_base
    T_br_in_cam = se3.invert(T_cam_in_world) @ T_right_in_world @ T_br_in_base
    T_cam_in_left = T_cam_in_base(T_bl_in_base, T_bl_in_cam)
    T_cam_in_right = T_cam_in_base(T_br_in_base, T_br_in_cam)
    np.testing.assert_allclose(T_cam_in_left, se3.invert(T_left_in_world) @ T_cam_in_world, atol=1e-12)
    T_rl = T_right_base_in_left_base(T_cam_in_left, T_cam_in_right)
    np.testing.assert_allclose(T_rl, se3.invert(T_left_in_world) @ T_right_in_world, atol=1e-12)


def test_bimanual_world_must_be_the_left_arm() -> None:
    st = station_from_config(StationConfig.model_validate(_cfg(world="arm1")))
    with pytest.raises(StationError, match=r"'world' is 'arm1' but the bimanual world is the left arm's base \('arm2'"):
        st.left_right()
    assert st.arm("arm1").name == "arm1"  # single-arm use is unaffected
