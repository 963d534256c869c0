"""batch: one board over a sequence of frames (lazy images), misses, corner noise."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from board_images import SIZE, board_pose, synthetic_image

from exocal import boards
from exocal.errors import DetectionError
from exocal.vision.batch import detect_frames, with_corner_noise

BOARD = boards.load_board("coarse-3x3-arm1")
OTHER = boards.load_board("coarse-3x3-arm2")


def test_detects_each_frame_and_marks_misses() -> None:
    rng = np.random.default_rng(0)
    seen = synthetic_image([(BOARD, board_pose(0.0))], rng)
    empty = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)
    read: list[int] = []

    def images():  # lazy: each frame is produced only when the detector asks for it
        for i, img in enumerate((seen, empty, seen)):
            read.append(i)
            yield img

    det = detect_frames(images(), BOARD, where="caps/x")
    assert read == [0, 1, 2]
    obs = det.observations
    assert obs[1] is None and obs[0] is not None and obs[2] is not None
    assert sorted(obs[0].ids.tolist()) == sorted(BOARD.ids) and obs[0].n_corners == 4 * len(BOARD.ids)
    assert det.first is not None and det.first.image_size == SIZE


def test_a_board_in_no_frame_names_where_and_why() -> None:
    rng = np.random.default_rng(1)
    frames = [synthetic_image([(OTHER, board_pose(0.0))], rng) for _ in range(2)]
    with pytest.raises(DetectionError, match=r"caps/x: in all 2 frames: no marker of board 'coarse-3x3-arm1'"):
        detect_frames(frames, BOARD, where="caps/x")
    assert detect_frames([], BOARD).observations == []  # no frame: nothing to refuse


def test_corner_noise_has_the_asked_sigma_and_skips_misses() -> None:
    rng = np.random.default_rng(2)
    obs = detect_frames([synthetic_image([(BOARD, board_pose(0.0))], rng)] * 40, BOARD).observations
    assert with_corner_noise(obs, 0.0, rng) == obs
    noisy = with_corner_noise([*obs, None], 0.5, np.random.default_rng(3))
    assert noisy[-1] is None
    d = np.concatenate([n.image_points_px - o.image_points_px for n, o in zip(noisy[:-1], obs, strict=True)])
    assert d.std() == pytest.approx(0.5, rel=0.05)
    assert np.array_equal(noisy[0].object_points_m, obs[0].object_points_m)


def test_a_pool_of_workers_gives_the_same_observations_in_order(tmp_path) -> None:
    """detect_sources in 2 worker processes = in this process, even after OpenCV's own threads ran here
    (a forked worker could hang on their locks); a frame that cannot be read raises its own error."""
    import functools

    import cv2

    from exocal.errors import InputFileError
    from exocal.files.capture_folder import read_image
    from exocal.vision.batch import detect_sources

    cv2.setNumThreads(2)
    cv2.GaussianBlur(np.zeros((2000, 2000), np.float32), (0, 0), 3.0)  # OpenCV's thread pool is running
    rng = np.random.default_rng(5)
    paths = []
    for i, x in enumerate((0.0, -0.02, 0.02, 0.01)):
        paths.append(tmp_path / f"{i}.png")
        cv2.imwrite(str(paths[-1]), synthetic_image([(BOARD, board_pose(x))], rng))
    cv2.imwrite(str(tmp_path / "empty.png"), np.full((SIZE[1], SIZE[0], 3), 90, np.uint8))
    paths.insert(2, tmp_path / "empty.png")
    load = functools.partial(read_image, expected_size=SIZE)
    ticks: list[int] = []
    pooled = detect_sources(paths, load, BOARD, workers=2, on_frame=ticks.append).observations
    alone = detect_sources(paths, load, BOARD, workers=1).observations
    assert ticks == list(range(len(paths)))
    assert pooled[2] is None and alone[2] is None
    for p, a in zip(pooled, alone, strict=True):
        if a is not None:
            assert p is not None and np.array_equal(p.ids, a.ids)
            np.testing.assert_array_equal(p.image_points_px, a.image_points_px)
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(InputFileError, match="cannot read image"):
        detect_sources([*paths, tmp_path / "bad.png"], load, BOARD, workers=2)


@pytest.mark.parametrize("kind", ["threads", "processes"])
def test_started_detection_collects_every_frame_in_order_and_always_shuts_down(tmp_path, monkeypatch, kind) -> None:
    """start_detection's workers (threads of this process, or processes from the fork server) detect while
    the caller goes on; collect gives the frames in order, the same as one thread; a pool left without
    collect is shut down by close."""
    import functools

    import cv2

    from exocal.files.capture_folder import read_gray
    from exocal.vision import pool
    from exocal.vision.batch import start_detection

    monkeypatch.setattr(pool, "default_workers", lambda: 2)  # a 2-core machine: workers=0 means threads
    assert pool.pool_plan(0) == ("threads", 2) and pool.pool_plan(1) == ("none", 1)
    assert pool.pool_plan(3) == ("processes", 3)
    workers = 0 if kind == "threads" else 3
    rng = np.random.default_rng(9)
    paths = []
    for i, x in enumerate((0.02, -0.02, 0.0, 0.015, -0.01, 0.005)):
        paths.append(tmp_path / f"{i}.png")
        cv2.imwrite(str(paths[-1]), synthetic_image([(BOARD, board_pose(x))], rng))
    load = functools.partial(read_gray, expected_size=SIZE)
    cv_threads = cv2.getNumThreads()
    with start_detection(paths, load, BOARD, workers=workers) as pending:
        assert pending.kind == kind and pending._pool is not None
        if kind == "threads":  # one OpenCV thread per detection thread while they run
            assert cv2.getNumThreads() == 1
        ticks: list[int] = []
        pooled = pending.collect(on_frame=ticks.append).observations
        assert cv2.getNumThreads() == cv_threads  # given back once every frame is in
        assert pending._pool is None  # the workers are gone with the last frame: no thread left for a fork
        assert not [t.name for t in threading.enumerate() if t.name.startswith("exocal-detect")]
    assert pending._pool is None and ticks == list(range(len(paths)))
    with start_detection(paths, load, BOARD, workers=1) as alone_pending:
        assert alone_pending.kind == "none"
        alone = alone_pending.collect().observations
    for p, a in zip(pooled, alone, strict=True):
        assert p is not None and a is not None
        np.testing.assert_array_equal(p.ids, a.ids)
        np.testing.assert_array_equal(p.image_points_px, a.image_points_px)
    first_x = [o.image_points_px[:, 0].mean() for o in pooled]
    assert np.argsort(first_x).tolist() != list(range(len(paths)))  # the frames differ: order is checked
    with start_detection(paths, load, BOARD, workers=workers) as unused:
        pass  # e.g. an error between start and collect
    assert unused._pool is None
    (tmp_path / "bad.png").write_bytes(b"not a png")
    from exocal.errors import InputFileError

    bad = start_detection([*paths, tmp_path / "bad.png"], load, BOARD, workers=workers)
    with bad, pytest.raises(InputFileError, match="cannot read image"):
        bad.collect()
