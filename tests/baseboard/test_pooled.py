"""Pooled PnP on synthetic projected points (no rendering): history, pooling, covariance honesty."""

from __future__ import annotations

import numpy as np
import pytest
from pool_synth import DIST, SPEC, T_BOARD_IN_CAM, K, frames, observation

from exocal.baseboard.pooled import (
    ArmPooler,
    PoseHistory,
    cam_in_base_cov,
    estimate_frame,
    pooled_solve,
    position_spread_mm,
)
from exocal.baseboard.station import T_cam_in_base
from exocal.errors import SolveError
from exocal.estimation.uncertainty import residual_sigma2, sigma_from_cov
from exocal.geometry import se3
from exocal.vision.detect import BoardObservation
from exocal.vision.pnp import project


def pos_err_mm(T: np.ndarray) -> float:
    return float(np.linalg.norm(T[:3, 3] - T_BOARD_IN_CAM[:3, 3]) * 1000)


def test_history_is_bounded_and_top_k_is_lowest_residual() -> None:
    rng = np.random.default_rng(0)
    hist = PoseHistory(max_size=5)
    sigmas = [0.5, 0.1, 0.9, 0.05, 0.3, 0.7, 0.2]
    for i, s in enumerate(sigmas):
        est = estimate_frame(f"f{i}", observation(s, rng), K, DIST)
        assert est is not None
        hist.add(est)
    assert len(hist) == 5 and [f.label for f in hist.frames] == ["f2", "f3", "f4", "f5", "f6"]
    top = hist.top_k(3)
    assert [f.label for f in top] == sorted((f.label for f in hist.frames), key=lambda lab: hist_rms(hist, lab))[:3]
    assert top[0].rms_px <= top[1].rms_px <= top[2].rms_px
    with pytest.raises(SolveError):
        hist.top_k(0)


def hist_rms(hist: PoseHistory, label: str) -> float:
    return next(f.rms_px for f in hist.frames if f.label == label)


def test_too_few_markers_is_not_a_detection() -> None:
    rng = np.random.default_rng(1)
    assert estimate_frame("one", observation(0.1, rng, ids=[217]), K, DIST) is None
    assert estimate_frame("two", observation(0.1, rng, ids=[217, 225]), K, DIST) is not None


def test_pooling_independent_noise_beats_single_frames() -> None:
    rng = np.random.default_rng(2)
    fs = frames(30, rng, sigma=0.3)
    pooled = pooled_solve(fs, K, DIST, static_corner_px=0.0)
    single = [pos_err_mm(f.T_board_in_cam) for f in fs]
    err = pos_err_mm(pooled.T_board_in_cam)
    assert pooled.n_frames == 30 and pooled.n_points == 30 * 36 and pooled.n_clusters == 36
    assert err < 0.5 * float(np.median(single)), (err, np.median(single))  # ~sqrt(30) expected


def test_cluster_covariance_sees_errors_repeated_across_frames() -> None:
    """Same offsets in every frame (a static scene): the independent-corner sigma is ~sqrt(n) too small."""
    rng = np.random.default_rng(3)
    n = 20
    static = rng.normal(0.0, 0.3, (36, 2))
    pooled = pooled_solve(frames(n, rng, sigma=0.01, static=static), K, DIST, static_corner_px=0.0)
    ratio = np.trace(pooled.cov6[3:, 3:]) / np.trace(pooled.cov6_independent[3:, 3:])
    assert n / 2 < ratio < 2 * n, ratio
    # independent noise: both estimates agree (the reported one is floored by the independent one)
    indep = pooled_solve(frames(n, rng, sigma=0.3), K, DIST, static_corner_px=0.0)
    ratio_ind = np.trace(indep.cov6[3:, 3:]) / np.trace(indep.cov6_independent[3:, 3:])
    assert 1.0 <= ratio_ind < 2.0, ratio_ind


@pytest.mark.slow
@pytest.mark.parametrize("static_sigma", [0.0, 0.3])
def test_reported_sigma_matches_monte_carlo_error(static_sigma: float) -> None:
    """Over many trials, RMS position error / mean reported sigma within 0.5x-2x (with or without repeats)."""
    rng = np.random.default_rng(4)
    errs, sigmas = [], []
    for _ in range(25):
        static = rng.normal(0.0, static_sigma, (36, 2)) if static_sigma else None
        fs = frames(10, rng, sigma=0.2, static=static)
        res = pooled_solve(fs, K, DIST, static_corner_px=0.0)
        T_true = T_cam_in_base(np.eye(4), T_BOARD_IN_CAM)
        T_est = T_cam_in_base(np.eye(4), res.T_board_in_cam)
        errs.append(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]) * 1000)
        sigmas.append(sigma_from_cov(cam_in_base_cov(np.eye(4), res.T_board_in_cam, res.cov6)).pos_mm)
    ratio = float(np.sqrt(np.mean(np.square(errs))) / np.mean(sigmas))
    assert 0.5 < ratio < 2.0, ratio


def test_static_floor_adds_one_frame_of_corner_error() -> None:
    rng = np.random.default_rng(5)
    fs = frames(10, rng, sigma=0.001)
    with_floor = pooled_solve(fs, K, DIST, static_corner_px=0.05)
    without = pooled_solve(fs, K, DIST, static_corner_px=0.0)
    np.testing.assert_allclose(with_floor.cov6 - without.cov6, with_floor.cov6_static, atol=1e-15)
    single = pooled_solve(fs[:1], K, DIST, static_corner_px=0.0)
    # the floor is one frame's covariance at 0.05 px: scale of the single-frame one by (0.05 / its sigma)^2
    s2 = residual_sigma2(single_residuals(single, fs[0]), 6)
    np.testing.assert_allclose(
        np.trace(with_floor.cov6_static[3:, 3:]), np.trace(single.cov6_independent[3:, 3:]) * 0.05**2 / s2, rtol=0.05
    )


def single_residuals(pooled, frame) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Residuals of a one-frame pooled solve (same points as the frame)."""
    return frame.image_points_px - project(frame.object_points_m, pooled.T_board_in_cam, K, DIST)


def test_arm_pooler_camera_in_mirrored_base() -> None:
    rng = np.random.default_rng(6)
    T_board_in_base = se3.make_T(np.eye(3), [-0.17523, -0.0196, -0.0041])  # a mirror_x mount
    p = ArmPooler(T_board_in_base, K, DIST, history_size=8)
    for i in range(12):
        p.add(f"f{i}", observation(0.05, rng))
    p.add("empty", BoardObservation(SPEC, np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 2))))
    res = p.solve(top_k=5)
    assert (p.n_seen, p.n_detected, len(p.history), res.pooled.n_frames) == (13, 12, 8, 5)
    truth = T_board_in_base @ se3.invert(T_BOARD_IN_CAM)
    pos_mm, rot_deg = se3.pose_error(res.T_cam_in_base, truth)
    assert pos_mm < 1.0 and rot_deg < 0.05
    assert len(res.single_T_cam_in_base) == 5 and res.spread_mm == position_spread_mm(res.single_T_cam_in_base)
    assert res.sigma.pos_mm >= res.sigma_independent.pos_mm


def test_warnings_for_tiny_markers_and_large_sigma() -> None:
    rng = np.random.default_rng(7)
    p = ArmPooler(np.eye(4), K, DIST)
    obs = observation(2.0, rng)
    p.add("f0", BoardObservation(obs.board, obs.ids, obs.object_points_m, obs.image_points_px, marker_px=12.0))
    res = p.solve()
    w = " ".join(p.warnings(res, image_height_px=720))
    assert "12 px" in w and "720p" in w and "uncertainty" in w and "closer camera" in w and "or 1080p" in w
    assert "or 1080p" not in " ".join(p.warnings(res, image_height_px=1080))
    with pytest.raises(SolveError, match="no frame with the board among 0 frames"):
        ArmPooler(np.eye(4), K, DIST).solve()


def test_position_spread() -> None:
    Ts = [se3.make_T(np.eye(3), [x, 0.0, 0.0]) for x in (0.0, 0.002)]
    assert position_spread_mm(Ts) == pytest.approx(1.0)
    assert position_spread_mm(Ts[:1]) == 0.0
