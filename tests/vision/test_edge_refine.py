"""The gradient stage of exocal.corners on synthetic views with known truth (small base-board markers)."""

from __future__ import annotations

import numpy as np
from board_images import K, board_pose, synthetic_image

from exocal import boards
from exocal.vision import detect
from exocal.vision.corners import refine_gradient
from exocal.vision.pnp import project


def _rms(obs: detect.BoardObservation, T: np.ndarray) -> float:
    d = obs.image_points_px - project(obs.object_points_m, T, K, np.zeros(5))
    return float(np.sqrt(np.mean(np.sum(d**2, axis=1))))


def test_edge_refit_is_closer_to_truth_than_subpix() -> None:
    spec = boards.load_board("coarse-3x3-arm1")
    T = board_pose(0.0, tilt_rad=0.7)
    img = synthetic_image([(spec, T)], np.random.default_rng(0), noise_dn=1.0)
    obs = detect.detect_boards(img, {"a": spec}, corner_refine="subpix")["a"]
    refined = detect.detect_boards(img, {"a": spec})["a"]  # default: edge lines + gradient stage
    assert len(obs.ids) == 9 and np.array_equal(refined.ids, obs.ids)
    assert _rms(refined, T) < 0.1 and _rms(refined, T) < 0.5 * _rms(obs, T), (_rms(refined, T), _rms(obs, T))


def test_unclear_marker_keeps_its_corners() -> None:
    flat = np.full((100, 100, 3), 128, np.uint8)  # no edges at all
    quad = np.array([[[20.0, 20.0], [60.0, 20.0], [60.0, 60.0], [20.0, 60.0]]])
    out, ok = refine_gradient(flat[..., 0], quad)
    assert not ok[0] and np.array_equal(out, quad)
    empty, ok0 = refine_gradient(flat[..., 0], np.zeros((0, 4, 2)))
    assert empty.shape == (0, 4, 2) and ok0.shape == (0,)
