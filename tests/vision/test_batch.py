"""batch: one board over a sequence of frames (lazy images), misses, corner noise."""

from __future__ import annotations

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
