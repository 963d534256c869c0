"""intrinsics: Zhang calibration from synthetic board views recovers K; distortion models; bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import synth

from exocal.errors import SolveError
from exocal.vision import intrinsics

K_REL_TOL = 1e-3  # 0.1 % on fx, fy, cx, cy
NOISE_PX = 0.1
DIST_TRUE = np.array([-0.12, 0.08, 0.0006, -0.0004, -0.02])
DIST_ABS_TOL = (0.01, 0.05, 3e-4, 3e-4, 0.1)  # k1, k2, p1, p2, k3 from 20 views at 0.1 px


def _views(dist: np.ndarray, n: int = 20, seed: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    sc = synth.make_scene(rng, n, "eye_in_hand", dist=dist, rot_sigma_rad=0.6)
    obs = synth.observations(sc, rng, NOISE_PX)
    return [o.object_points_m for o in obs], [o.image_points_px for o in obs]  # type: ignore[union-attr]


@pytest.fixture(scope="module")
def views_no_dist() -> tuple[list[np.ndarray], list[np.ndarray]]:
    return _views(np.zeros(5))


@pytest.mark.parametrize("model", ["none", "k1k2", "full"])
def test_recovers_K(views_no_dist: tuple[list[np.ndarray], list[np.ndarray]], model: str) -> None:
    obj, img = views_no_dist
    fit = intrinsics.calibrate(obj, img, synth.SIZE, model)
    K, Kt = fit.K, synth.K_TRUE
    for (r, c), name in zip(((0, 0), (1, 1), (0, 2), (1, 2)), ("fx", "fy", "cx", "cy"), strict=True):
        assert abs(K[r, c] / Kt[r, c] - 1) < K_REL_TOL, f"{model}: {name} = {K[r, c]:.2f} vs {Kt[r, c]:.2f}"
    assert fit.rms_px < 2 * NOISE_PX
    assert fit.dist.shape == (5,)
    assert len(fit.T_board_in_cam) == len(obj)


def test_distortion_models_free_only_their_coefficients() -> None:
    obj, img = _views(DIST_TRUE, seed=1)
    full = intrinsics.calibrate(obj, img, synth.SIZE, "full")
    for k, tol in enumerate(DIST_ABS_TOL):
        assert abs(full.dist[k] - DIST_TRUE[k]) < tol, f"dist[{k}] = {full.dist[k]:.5f} vs {DIST_TRUE[k]}"
    assert full.rms_px < 2 * NOISE_PX
    for model, free in intrinsics.DIST_MODELS.items():
        fit = intrinsics.calibrate(obj, img, synth.SIZE, model)
        fixed = [k for k in range(5) if k not in free]
        assert np.all(fit.dist[fixed] == 0.0), f"{model}: fixed coefficients moved: {fit.dist}"
        if model != "full":  # a model missing real distortion fits worse than the full one
            assert fit.rms_px > full.rms_px


def test_dist_model_flags() -> None:
    assert intrinsics.dist_model_flags("full") == 0
    none = intrinsics.dist_model_flags("none")
    for flag in (cv2.CALIB_FIX_K1, cv2.CALIB_FIX_K2, cv2.CALIB_FIX_K3, cv2.CALIB_ZERO_TANGENT_DIST):
        assert none & flag
    assert intrinsics.dist_model_flags("k1k2p1p2") == cv2.CALIB_FIX_K3


def test_unknown_model_lists_the_choices() -> None:
    with pytest.raises(SolveError) as exc:
        intrinsics.dist_model_flags("rational")
    msg = str(exc.value)
    assert "unknown distortion model 'rational'" in msg
    assert all(m in msg for m in intrinsics.DIST_MODELS)


def test_too_few_views(views_no_dist: tuple[list[np.ndarray], list[np.ndarray]]) -> None:
    obj, img = views_no_dist
    with pytest.raises(SolveError, match=">= 3 board views, got 2"):
        intrinsics.calibrate(obj[:2], img[:2], synth.SIZE)


def test_K_guess_is_used(views_no_dist: tuple[list[np.ndarray], list[np.ndarray]]) -> None:
    obj, img = views_no_dist
    guess = synth.K_TRUE * np.array([[1.02, 1, 1.01], [1, 0.98, 0.99], [1, 1, 1]])
    fit = intrinsics.calibrate(obj, img, synth.SIZE, "none", K_guess=guess)
    assert abs(fit.K[0, 0] / synth.K_TRUE[0, 0] - 1) < K_REL_TOL
