"""Frame sources, intrinsics loading, key readers."""

from __future__ import annotations

import io
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from board_images import SIZE, K, board_pose, synthetic_image, write_intrinsics

from exocal import boards
from exocal.camera.sources import (
    CameraSource,
    FolderSource,
    VideoSource,
    key_reader,
    load_intrinsics,
    open_source,
    stream_keys,
)
from exocal.errors import InputFileError
from exocal.schema import CameraIntrinsics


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


def test_load_intrinsics_from_a_calibration_of_solve(tmp_path: Path) -> None:
    """The K and distortion a solve refined (calibration.json) serve pool-pnp as they are."""
    import result_samples

    from exocal.schema.json_io import save_model

    cal = result_samples.calibration(np.random.default_rng(0))
    save_model(cal, tmp_path / "calibration.json")
    intr = load_intrinsics(tmp_path / "calibration.json")
    assert intr.K == cal.K and intr.dist == cal.dist and intr.image_size == cal.image_size
    data = json.loads((tmp_path / "calibration.json").read_text())
    del data["K"]
    (tmp_path / "broken.json").write_text(json.dumps(data))
    with pytest.raises(InputFileError, match=r"not a valid CalibrationResult.*'K'"):
        load_intrinsics(tmp_path / "broken.json")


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
    from exocal.vision.detect import detect_board
    from exocal.vision.pnp import project

    spec = boards.load_board("coarse-3x3-arm2")
    T = board_pose(0.02)
    obs, _ = detect_board(synthetic_image([(spec, T)], np.random.default_rng(1), noise_dn=0.0), spec)
    assert len(obs.ids) == 9
    d = obs.image_points_px - project(obs.object_points_m, T, K, np.zeros(5))
    assert float(np.sqrt(np.mean(np.sum(d**2, axis=1)))) < 0.3
