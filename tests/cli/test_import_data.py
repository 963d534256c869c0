"""`exocal import` through typer's CliRunner: each format, --link, EXIF warning, and every bad input
(exit 1, one line naming the file, nothing written)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.files.capture_folder import load_capture, read_image
from exocal.geometry import se3

runner = CliRunner()
N = 4
SIZE = (64, 48)
ARUCO_FINDER = (
    "target_finder:\n  type: ArucoGridTargetFinder\n  rows: 3\n  cols: 4\n"
    "  aruco_marker_dim: 0.04\n  marker_gap: 0.01\n  dictionary: 10\n"
)
CHARUCO_FINDER = (
    "target_finder:\n  type: CharucoGridTargetFinder\n  rows: 7\n  cols: 5\n"
    "  chessboard_dim: 0.036195\n  aruco_marker_dim: 0.018256\n  dictionary: 10\n"
)
CIRCLE_FINDER = "target_finder:\n  type: ModifiedCircleGridTargetFinder\n  rows: 10\n  cols: 10\n  spacing: 0.0254\n"


def _poses(n: int = N) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    return [se3.random_pose(rng, 0.8) for _ in range(n)]


def _image(path: Path, k: int) -> None:
    img = np.full((SIZE[1], SIZE[0], 3), 40 * k % 255, np.uint8)
    assert cv2.imwrite(str(path), img)


def _pose_yaml(path: Path, T: np.ndarray) -> None:
    q = [float(v) for v in np.roll(se3.R_to_quat_wxyz(T[:3, :3]), -1)]  # x, y, z, w
    x, y, z = (float(v) for v in T[:3, 3])
    path.write_text(f"x: {x!r}\ny: {y!r}\nz: {z!r}\nqx: {q[0]!r}\nqy: {q[1]!r}\nqz: {q[2]!r}\nqw: {q[3]!r}\n")


def make_ic(root: Path, finder: str = ARUCO_FINDER, static: bool = True) -> Path:
    """An industrial_calibration data folder: cal_data.yaml, images/, poses/ (in a shuffled order)."""
    (root / "images").mkdir(parents=True)
    (root / "poses").mkdir()
    order = [2, 0, 3, 1]
    lines = ["data:"]
    for k, T in zip(order, _poses(), strict=True):
        _image(root / "images" / f"{k}.png", k)
        _pose_yaml(root / "poses" / f"{k}.yaml", T)
        lines += [f"  - image: images/{k}.png", f"    pose: poses/{k}.yaml"]
    intr = "intrinsics:\n  fx: 50.0\n  fy: 51.0\n  cx: 32.0\n  cy: 24.0\n"
    (root / "cal_data.yaml").write_text(
        "\n".join(lines) + "\n" + finder + intr + f"static_camera: {'true' if static else 'false'}\n"
    )
    return root


def make_poses_folder(root: Path, kind: str = "matrix") -> Path:
    root.mkdir(parents=True)
    for k, T in enumerate(_poses()):
        _image(root / f"img_{k}.png", k)
        if kind == "matrix":
            (root / f"img_{k}.json").write_text(json.dumps(T.ravel().tolist()))
        elif kind == "wxyz":
            q = se3.R_to_quat_wxyz(T[:3, :3])
            (root / f"img_{k}.txt").write_text(" ".join(str(v) for v in [*T[:3, 3], *q]))
        else:
            (root / f"img_{k}.yaml").write_text(f"joint_positions: [0.0, -0.5, 0.1, -2.0, 0.0, 1.8, {0.1 * k}]\n")
    return root


def _run(*args: object) -> tuple[int, str]:
    res = runner.invoke(app, ["import", *[str(a) for a in args]])
    return res.exit_code, " ".join(res.output.split())


def test_industrial_calibration_grid_target(tmp_path: Path) -> None:
    src = make_ic(tmp_path / "ic")
    code, text = _run("industrial-calibration", src / "cal_data.yaml", "--out", tmp_path / "cap")
    assert code == 0, text
    assert "4 frames (copied), mode eye_to_hand" in text and "dist none" in text
    cap = load_capture(tmp_path / "cap")
    m = cap.manifest
    assert m.mode == "eye_to_hand" and m.camera.dist is None
    assert m.camera.K == [[50.0, 0.0, 32.0], [0.0, 51.0, 24.0], [0.0, 0.0, 1.0]]
    assert tuple(m.camera.image_size) == SIZE
    assert (cap.board.markers_x, cap.board.markers_y, cap.board.dictionary) == (4, 3, "DICT_6X6_250")
    assert cap.board.ids == list(range(12)) and cap.board.marker_separation_m == pytest.approx(0.01)
    # frames in the file's order (2, 0, 3, 1), poses as given, images byte-identical
    poses = _poses()
    for k, (i, fr) in enumerate(zip([2, 0, 3, 1], m.frames, strict=True)):
        assert fr.image == f"frames/{k:03d}.png"
        np.testing.assert_allclose(cap.T_hand_in_world[k], poses[k], atol=1e-12)
        assert (tmp_path / "cap" / fr.image).read_bytes() == (src / "images" / f"{i}.png").read_bytes()


def test_industrial_calibration_charuco_target_and_moving_camera(tmp_path: Path) -> None:
    src = make_ic(tmp_path / "ic", CHARUCO_FINDER, static=False)
    code, text = _run("industrial-calibration", src, "--out", tmp_path / "cap", "--link")
    assert code == 0, text
    cap = load_capture(tmp_path / "cap")
    assert cap.manifest.mode == "eye_in_hand"
    b = json.loads((tmp_path / "cap" / "capture.json").read_text())["board"]
    assert b["kind"] == "charuco" and b["dictionary"] == "DICT_6X6_250"
    assert (b["squares_x"], b["squares_y"]) == (5, 7)
    assert (b["square_length_m"], b["marker_length_m"]) == (0.036195, 0.018256)
    assert all(p.is_symlink() for p in cap.image_paths)


def test_unsupported_target_finder_names_the_supported_ones(tmp_path: Path) -> None:
    src = make_ic(tmp_path / "ic", CIRCLE_FINDER)
    code, text = _run("industrial-calibration", src, "--out", tmp_path / "cap")
    assert code == 1
    assert "ModifiedCircleGridTargetFinder has no exocal board" in text
    assert "CharucoGridTargetFinder, ArucoGridTargetFinder" in text
    assert not (tmp_path / "cap").exists()


@pytest.mark.parametrize("kind", ["matrix", "wxyz", "joints"])
def test_poses_folder(tmp_path: Path, kind: str) -> None:
    src = make_poses_folder(tmp_path / "src", kind)
    intr = tmp_path / "intr.json"
    intr.write_text(json.dumps({"K": [[50, 0, 32], [0, 50, 24], [0, 0, 1]], "image_size": list(SIZE)}))
    args = ["poses-folder", src, "--out", tmp_path / "cap", "--mode", "eye_in_hand", "--board", "hand-4x2"]
    args += ["--intrinsics", intr]
    args += {"matrix": [], "wxyz": ["--quat-order", "wxyz"], "joints": ["--robot", "panda"]}[kind]
    code, text = _run(*args)
    assert code == 0, text
    cap = load_capture(tmp_path / "cap")
    assert cap.manifest.mode == "eye_in_hand" and cap.manifest.board == "hand-4x2"
    assert cap.manifest.camera.dist == [0.0] * 5 and len(cap.image_paths) == N
    if kind == "joints":
        assert cap.manifest.robot is not None and cap.manifest.robot.model == "panda"
        assert cap.manifest.frames[3].joint_positions == pytest.approx([0.0, -0.5, 0.1, -2.0, 0.0, 1.8, 0.3])
    else:
        for k, T in enumerate(_poses()):
            np.testing.assert_allclose(cap.T_hand_in_world[k], T, atol=1e-9)


def test_exif_rotated_jpeg_is_kept_as_delivered_with_a_warning(tmp_path: Path) -> None:
    src = make_poses_folder(tmp_path / "src")
    for k in range(N):
        (src / f"img_{k}.png").unlink()
        exif = Image.Exif()
        exif[0x0112] = 6  # rotated 90 deg clockwise on display
        Image.new("RGB", SIZE, (10 * k, 0, 0)).save(src / f"img_{k}.jpg", exif=exif.tobytes())
    code, text = _run("poses-folder", src, "--out", tmp_path / "cap", "--mode", "eye_to_hand", "--board", "hand-4x2")
    assert code == 0, text
    assert "4 image(s) carry an EXIF orientation tag" in text and "rotated 90 deg clockwise" in text
    cap = load_capture(tmp_path / "cap")
    assert tuple(cap.manifest.camera.image_size) == SIZE  # as stored, not turned
    assert read_image(cap.image_paths[0], SIZE).shape[:2] == (SIZE[1], SIZE[0])


def _bad_ic(tmp_path: Path, what: str) -> Path:
    src = make_ic(tmp_path / "ic")
    if what == "missing image":
        (src / "images" / "3.png").unlink()
    elif what == "bad pose":
        (src / "poses" / "0.yaml").write_text("x: [0.1, 0.2\n")
    elif what == "quaternion":
        (src / "poses" / "3.yaml").write_text("x: 0\ny: 0\nz: 0\nqx: 0.1\nqy: 0\nqz: 0\nqw: 0.9\n")
    return src


@pytest.mark.parametrize(
    ("what", "file", "message"),
    [
        ("missing image", "images/3.png", "image file not found"),
        ("bad pose", "poses/0.yaml", "invalid YAML at line"),
        ("quaternion", "poses/3.yaml", "is not unit length: norm 0.905539 (off by 9.45e-02"),
    ],
)
def test_industrial_calibration_bad_input(tmp_path: Path, what: str, file: str, message: str) -> None:
    src = _bad_ic(tmp_path, what)
    out = tmp_path / "cap"
    code, text = _run("industrial-calibration", src, "--out", out)
    assert code == 1
    assert str(src / file) in text and message in text, text
    assert text.count("error:") == 1
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["ic"]  # no temp folder left either


@pytest.mark.parametrize(
    ("what", "file", "message"),
    [
        ("extra pose", "img_9.json", "no image for this pose file (4 images, 5 pose files"),
        ("missing pose", "img_2.png", "no pose file for this image (4 images, 3 pose files"),
        ("broken image", "img_1.png", "cannot read image (not an image, or truncated)"),
        ("bad pose", "img_0.json", "invalid JSON at line 1"),
    ],
)
def test_poses_folder_bad_input(tmp_path: Path, what: str, file: str, message: str) -> None:
    src = make_poses_folder(tmp_path / "src")
    if what == "extra pose":
        (src / "img_9.json").write_text(json.dumps(np.eye(4).ravel().tolist()))
    elif what == "missing pose":
        (src / "img_2.json").unlink()
    elif what == "broken image":
        (src / "img_1.png").write_bytes(b"not a png")
    else:
        (src / "img_0.json").write_text("[1, 0, 0,")
    out = tmp_path / "cap"
    code, text = _run("poses-folder", src, "--out", out, "--mode", "eye_to_hand", "--board", "hand-4x2")
    assert code == 1
    assert str(src / file) in text and message in text, text
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["src"]


def test_existing_output_is_refused_first(tmp_path: Path) -> None:
    out = tmp_path / "cap"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, text = _run("industrial-calibration", tmp_path / "nope.yaml", "--out", out)
    assert code == 1 and "already exists" in text and "nothing was written" in text
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_output_under_a_file_is_refused(tmp_path: Path) -> None:
    src = make_ic(tmp_path / "ic")
    blocker = tmp_path / "notes.txt"
    blocker.write_text("keep")
    code, text = _run("industrial-calibration", src, "--out", blocker / "cap")
    assert code == 1 and f"--out {blocker / 'cap'}" in text and "is a file, not a folder" in text, text
    assert blocker.read_text() == "keep"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["csv", "x"], "unknown import format 'csv': expected one of industrial-calibration, poses-folder"),
        (["poses-folder", "x", "--mode", "eye_to_hand"], "poses-folder needs --mode"),
        (["industrial-calibration", "x", "--mode", "eye_to_hand"], "--mode: not used by industrial-calibration"),
    ],
)
def test_option_errors(tmp_path: Path, args: list[str], message: str) -> None:
    code, text = _run(*args, "--out", tmp_path / "cap")
    assert code == 1 and message in text, text


def test_an_empty_output_folder_is_filled_and_board_override(tmp_path: Path) -> None:
    src = make_ic(tmp_path / "ic")
    out = tmp_path / "cap"
    out.mkdir()
    code, text = _run("industrial-calibration", src, "--out", out, "--board", "hand-4x2")
    assert code == 0, text
    assert load_capture(out).board.name == "hand-4x2"
