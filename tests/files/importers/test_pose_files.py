"""Pose files of other tools: every layout to T_hand_in_world, and one-line errors for bad ones."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from exocal.errors import InputFileError
from exocal.files.importers.pose_files import parse_pose, read_pose_data
from exocal.geometry import se3


@pytest.fixture
def T() -> np.ndarray:
    return se3.random_pose(np.random.default_rng(3), 1.0)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _xyzw(T: np.ndarray) -> np.ndarray:
    return np.roll(se3.R_to_quat_wxyz(T[:3, :3]), -1)  # (w, x, y, z) -> (x, y, z, w)


def test_matrix_layouts_round_trip(tmp_path: Path, T: np.ndarray) -> None:
    files = [
        _write(tmp_path / "a.json", json.dumps(T.ravel().tolist())),
        _write(tmp_path / "b.json", json.dumps({"matrix": T.tolist()})),
        _write(tmp_path / "c.yaml", "T_hand_in_world:\n" + "".join(f"  - {row.tolist()}\n" for row in T)),
        _write(tmp_path / "d.txt", "\n".join(" ".join(f"{v:.17g}" for v in row) for row in T)),
        _write(tmp_path / "e.txt", ", ".join(f"{v:.17g}" for v in T[:3].ravel())),  # 3x4
    ]
    for f in files:
        pose = parse_pose(read_pose_data(f), f)
        assert pose.T_hand_in_world is not None and pose.joint_positions is None
        np.testing.assert_allclose(pose.T_hand_in_world, T, atol=1e-12, err_msg=f.name)


def test_quaternion_layouts_and_orders(tmp_path: Path, T: np.ndarray) -> None:
    x, y, z = T[:3, 3]
    qx, qy, qz, qw = _xyzw(T)
    named = _write(tmp_path / "n.yaml", f"x: {x}\ny: {y}\nz: {z}\nqx: {qx}\nqy: {qy}\nqz: {qz}\nqw: {qw}\n")
    ros = _write(
        tmp_path / "r.json",
        json.dumps(
            {"pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
        ),
    )
    for f in (named, ros):
        np.testing.assert_allclose(parse_pose(read_pose_data(f), f).T_hand_in_world, T, atol=1e-12)
    xyzw = _write(tmp_path / "xyzw.txt", f"{x} {y} {z} {qx} {qy} {qz} {qw}")
    wxyz = _write(tmp_path / "wxyz.txt", f"{x} {y} {z} {qw} {qx} {qy} {qz}")
    np.testing.assert_allclose(parse_pose(read_pose_data(xyzw), xyzw, quat_order="xyzw").T_hand_in_world, T, atol=1e-12)
    np.testing.assert_allclose(parse_pose(read_pose_data(wxyz), wxyz, quat_order="wxyz").T_hand_in_world, T, atol=1e-12)
    # the other order gives another rotation: the order matters and is not guessed
    other = parse_pose(read_pose_data(wxyz), wxyz, quat_order="xyzw").T_hand_in_world
    assert other is not None and not np.allclose(other, T, atol=1e-3)


def test_seven_bare_numbers_need_a_stated_layout(tmp_path: Path) -> None:
    f = _write(tmp_path / "p.txt", "0 0 0 0 0 0 1")
    with pytest.raises(InputFileError, match="7 numbers"):
        parse_pose(read_pose_data(f), f)
    joints = parse_pose(read_pose_data(f), f, pose_format="joints")
    assert joints.joint_positions is not None and joints.joint_positions.tolist() == [0, 0, 0, 0, 0, 0, 1]


def test_millimetres_scale_positions(tmp_path: Path) -> None:
    f = _write(tmp_path / "p.yaml", "x: 100\ny: -20\nz: 500\nqx: 0\nqy: 0\nqz: 0\nqw: 1\n")
    pose = parse_pose(read_pose_data(f), f, position_scale=0.001)
    assert pose.T_hand_in_world is not None
    np.testing.assert_allclose(pose.T_hand_in_world[:3, 3], [0.1, -0.02, 0.5])


def test_non_unit_quaternion_says_by_how_much(tmp_path: Path) -> None:
    f = _write(tmp_path / "p.yaml", "x: 0\ny: 0\nz: 0\nqx: 0\nqy: 0\nqz: 0\nqw: 1.02\n")
    with pytest.raises(InputFileError, match=r"not unit length: norm 1\.020000 \(off by 2\.00e-02") as e:
        parse_pose(read_pose_data(f), f)
    assert str(f) in str(e.value)


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("bad.yaml", "x: [1, 2\n", "invalid YAML at line"),
        ("bad.json", '{"x": 1,', "invalid JSON at line 1"),
        ("bad.txt", "1 2 three", "expected numbers only, found 'three'"),
        ("few.txt", "1 2 3 4 5", "found 5 numbers"),
        ("keys.yaml", "foo: 1\n", "unrecognised pose keys"),
        ("skew.txt", "1 0 0 0  0.5 1 0 0  0 0 1 0  0 0 0 1", "not a rotation"),
        ("row.txt", "1 0 0 0  0 1 0 0  0 0 1 0  1 0 0 1", "last row"),
    ],
)
def test_bad_pose_files_name_the_file(tmp_path: Path, name: str, text: str, match: str) -> None:
    f = _write(tmp_path / name, text)
    with pytest.raises(InputFileError, match=match) as e:
        parse_pose(read_pose_data(f), f)
    assert str(e.value).startswith(str(f)) and "\n" not in str(e.value)


def test_missing_pose_file(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="pose file not found"):
        read_pose_data(tmp_path / "nope.yaml")
