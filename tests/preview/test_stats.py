"""Per-frame preview numbers on synthetic boards with known pose."""

from __future__ import annotations

import math

import numpy as np
from board_images import SIZE, K, board_pose, synthetic_image

from exocal import boards
from exocal.geometry import se3
from exocal.preview.stats import board_tilts_deg, frame_stats, guess_K

DIST_TOL_M = 0.005
TILT_TOL_DEG = 1.0


def test_frame_stats_recovers_distance_tilt_and_marker_size() -> None:
    spec = boards.load_board("coarse-3x3-arm1")
    T = board_pose(0.02, tilt_rad=0.5)
    img = synthetic_image([(spec, T)], np.random.default_rng(1))
    s = frame_stats(img, spec, K, np.zeros(5))
    assert s.found and s.n_markers == len(spec.ids)
    assert s.image_size == SIZE
    assert s.distance_m is not None and abs(s.distance_m - np.linalg.norm(T[:3, 3])) < DIST_TOL_M
    assert s.residual_px is not None and s.residual_px < 0.5
    assert s.tilt_deg is not None and abs(s.tilt_deg - math.degrees(0.5)) < TILT_TOL_DEG
    tx, ty = board_tilts_deg(T)
    assert s.tilt_x_deg is not None and abs(s.tilt_x_deg - tx) < TILT_TOL_DEG
    assert s.tilt_y_deg is not None and abs(s.tilt_y_deg - ty) < TILT_TOL_DEG
    assert s.marker_px is not None and 20 < s.marker_px < 120
    d = s.as_dict()
    assert d["n_markers"] == len(spec.ids) and d["distance_m"] is not None


def test_no_board_gives_no_pose() -> None:
    spec = boards.load_board("coarse-3x3-arm1")
    s = frame_stats(np.full((SIZE[1], SIZE[0], 3), 90, np.uint8), spec, K, np.zeros(5))
    assert not s.found and s.T_board_in_cam is None and s.distance_m is None and s.tilt_deg is None
    assert s.as_dict()["residual_px"] is None


def test_tilts_ignore_the_normal_sign_and_split_the_axes() -> None:
    square = se3.make_T(se3.rpy_to_R([np.pi, 0.0, 0.0]), [0.0, 0.0, 0.5])  # normal towards the camera
    assert np.allclose(board_tilts_deg(square), (0.0, 0.0), atol=1e-9)
    flipped = square.copy()
    flipped[:3, :3] = flipped[:3, :3] @ se3.rpy_to_R([np.pi, 0.0, 0.0])  # normal away
    assert np.allclose(board_tilts_deg(flipped), (0.0, 0.0), atol=1e-9)
    about_x = se3.make_T(se3.rpy_to_R([np.pi + 0.3, 0.0, 0.0]), [0.0, 0.0, 0.5])
    tx, ty = board_tilts_deg(about_x)
    assert abs(abs(tx) - math.degrees(0.3)) < 1e-9 and abs(ty) < 1e-9


def test_guessed_K_is_centred() -> None:
    Kg = guess_K((640, 480))
    assert Kg[0, 0] == 640 and Kg[0, 2] == 319.5 and Kg[1, 2] == 239.5
