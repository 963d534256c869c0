"""Frame sources, intrinsics loading, key readers; also the synthetic multi-board images the CLI tests use."""

from __future__ import annotations

import io
import json
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import pytest

from exocal import boards, se3
from exocal.errors import InputFileError
from exocal.schema import BoardSpec, CameraIntrinsics
from exocal.sources import (
    CameraSource,
    FolderSource,
    VideoSource,
    check_image_size,
    key_reader,
    load_intrinsics,
    open_source,
    stream_keys,
)

#: Small synthetic camera: 800x600, boards ~0.4 m away, markers ~55 px.
SIZE = (800, 600)
K = np.array([[780.0, 0.0, 401.5], [0.0, 781.0, 297.0], [0.0, 0.0, 1.0]])
QUIET_PX = 30


def synthetic_image(
    views: Sequence[tuple[BoardSpec, np.ndarray]], rng: np.random.Generator, noise_dn: float = 2.0
) -> np.ndarray:
    """(H, W, 3) BGR: each board (with a white quiet zone) warped to ``T_board_in_cam`` on a grey background."""
    img = np.full((SIZE[1], SIZE[0]), 90.0)
    for spec, T in views:
        px_per_m = 2.0 * 55 / spec.marker_length_m  # supersampled texture
        tex = cv2.copyMakeBorder(boards.board_image(spec, px_per_m), QUIET_PX, QUIET_PX, QUIET_PX, QUIET_PX,
                                 cv2.BORDER_CONSTANT, value=255)  # fmt: skip
        w, h = boards.extent_m(spec)
        # texture pixel (u, v) centre -> board point (x, y, 0); the marker area starts at u = QUIET_PX - 0.5
        A = np.array([[1 / px_per_m, 0, -w / 2 - (QUIET_PX - 0.5) / px_per_m],
                      [0, -1 / px_per_m, h / 2 + (QUIET_PX - 0.5) / px_per_m], [0, 0, 1]])  # fmt: skip
        H = K @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]]) @ A
        warped = cv2.warpPerspective(tex.astype(np.float32), H, SIZE, flags=cv2.INTER_AREA, borderValue=-1)
        img = np.where(warped >= 0, warped, img)
    img = img + rng.normal(0.0, noise_dn, img.shape)
    gray = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)


def board_pose(x_m: float, tilt_rad: float = 0.5) -> np.ndarray:
    """A board facing the camera at lateral offset ``x_m``, ~0.42 m away, tilted about its x."""
    return se3.make_T(se3.rpy_to_R([np.pi - tilt_rad, 0.0, 0.1]), [x_m, 0.02, 0.42])


def write_intrinsics(path: Path, size: tuple[int, int] = SIZE) -> Path:
    path.write_text(CameraIntrinsics(K=K.tolist(), dist=[0.0] * 5, image_size=size).model_dump_json())
    return path


def test_folder_source_reads_images_in_name_order(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    spec = boards.load_board("coarse-3x3-arm1")
    for name in ("b.png", "a.png", "c.jpg"):
        cv2.imwrite(str(tmp_path / name), synthetic_image([(spec, board_pose(0.0))], rng))
    (tmp_path / "notes.txt").write_text("not an image")
    src = open_source(str(tmp_path))
    assert isinstance(src, FolderSource) and not src.live and len(src) == 3
    got = list(src.frames())
    assert [lab for lab, _ in got] == ["a.png", "b.png", "c.jpg"]
    assert got[0][1].shape == (SIZE[1], SIZE[0], 3)


def test_folder_without_images_and_missing_paths_are_errors(tmp_path: Path) -> None:
    with pytest.raises(InputFileError, match="no images"):
        open_source(str(tmp_path))
    with pytest.raises(InputFileError, match="not found: expected a folder of images, a video file"):
        open_source(str(tmp_path / "nope"))
    img = tmp_path / "one.png"
    cv2.imwrite(str(img), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputFileError, match="single image"):
        open_source(str(img))
    bad = tmp_path / "broken"
    bad.mkdir()
    (bad / "x.png").write_bytes(b"not a png")
    with pytest.raises(InputFileError, match="cannot read image"):
        list(open_source(str(bad)).frames())


def test_video_source_yields_every_frame(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"MJPG"), 15, (64, 48))
    assert vw.isOpened()
    for i in range(5):
        vw.write(np.full((48, 64, 3), 40 * i, np.uint8))
    vw.release()
    src = open_source(str(path))
    assert isinstance(src, VideoSource)
    got = list(src.frames())
    assert [lab for lab, _ in got] == [f"clip.avi#{i:05d}" for i in range(5)]
    assert abs(float(got[3][1].mean()) - 120.0) < 5.0
    (tmp_path / "fake.mp4").write_text("no video")
    with pytest.raises(InputFileError, match="cannot open as a video"):
        open_source(str(tmp_path / "fake.mp4"))


def test_load_intrinsics_from_file_or_capture_manifest(tmp_path: Path) -> None:
    intr = load_intrinsics(write_intrinsics(tmp_path / "intr.json"))
    assert intr.image_size == SIZE and np.allclose(intr.K, K)
    manifest = {
        "format": "exocal.capture/1", "mode": "eye_to_hand", "board": "coarse-3x3-arm1",
        "camera": {"image_size": [800, 600], "K": K.tolist(), "dist": [0.1, 0, 0, 0, 0]}, "frames": [],
    }  # fmt: skip
    (tmp_path / "capture.json").write_text(json.dumps(manifest))
    intr2 = load_intrinsics(tmp_path / "capture.json")
    assert intr2.dist[0] == 0.1 and intr2.image_size == SIZE
    manifest["camera"]["K"] = None  # type: ignore[index]
    (tmp_path / "capture.json").write_text(json.dumps(manifest))
    with pytest.raises(InputFileError, match=r"camera\.K' is null"):
        load_intrinsics(tmp_path / "capture.json")
    (tmp_path / "bad.json").write_text(json.dumps({"K": [[1, 0, 0]], "image_size": [8, 6]}))
    with pytest.raises(InputFileError, match=r"not a valid CameraIntrinsics.*field 'K'"):
        load_intrinsics(tmp_path / "bad.json")


def test_check_image_size_names_both_sizes() -> None:
    intr = CameraIntrinsics(K=K.tolist(), image_size=(1280, 720))
    with pytest.raises(InputFileError, match="intrinsics are for 1280x720 images but frame 'f0' is 800x600"):
        check_image_size(np.zeros((600, 800, 3), np.uint8), intr, "f0", "intr.json")
    check_image_size(np.zeros((720, 1280, 3), np.uint8), intr, "f0", "intr.json")


def test_stream_keys_one_char_per_frame_and_eof_quits() -> None:
    read = stream_keys(io.StringIO("c. Y"))
    assert [read() for _ in range(6)] == ["c", ".", None, "y", "q", "q"]
    with key_reader(io.StringIO("x")) as r:  # not a terminal: the stream reader
        assert r() == "x" and r() == "q"


def test_camera_source_wraps_a_live_camera() -> None:
    class Fake:
        name = "fake"
        image_size = (8, 6)
        closed = False

        def grab(self) -> np.ndarray:
            return np.zeros((6, 8, 3), np.uint8)

        def intrinsics_hint(self) -> CameraIntrinsics:
            return CameraIntrinsics(K=K.tolist(), image_size=(8, 6))

        def close(self) -> None:
            self.closed = True

    cam = Fake()
    src = CameraSource(cam)
    it = src.frames()
    assert src.live and [next(it)[0] for _ in range(2)] == ["fake#00000", "fake#00001"]
    hint = src.intrinsics_hint()
    assert hint is not None and hint.image_size == (8, 6)
    src.close()
    assert cam.closed


def test_synthetic_image_puts_corners_where_projection_says() -> None:
    """The CLI tests' images are only useful if the warp matches the pinhole model."""
    from exocal.detect import detect_board
    from exocal.pnp import project

    spec = boards.load_board("coarse-3x3-arm2")
    T = board_pose(0.02)
    obs, _ = detect_board(synthetic_image([(spec, T)], np.random.default_rng(1), noise_dn=0.0), spec)
    assert len(obs.ids) == 9
    d = obs.image_points_px - project(obs.object_points_m, T, K, np.zeros(5))
    assert float(np.sqrt(np.mean(np.sum(d**2, axis=1)))) < 0.3
