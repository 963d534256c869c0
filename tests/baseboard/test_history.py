"""Single-frame estimates and the bounded history (their pooling is tested in test_pool / test_mean_image)."""

from __future__ import annotations

import dataclasses

import numpy as np
from pool_synth import DIST, K, observation

from exocal.baseboard.history import MAX_LAYOUT_RMS_FRACTION, PoseHistory, estimate_frame, fits_layout
from exocal.vision.pnp import solve_pnp


def test_estimate_keeps_a_patch_only_with_the_image() -> None:
    rng = np.random.default_rng(0)
    obs = observation(0.05, rng)
    without = estimate_frame("a", obs, K, DIST)
    gray = np.full((1080, 1920), 200, dtype=np.uint8)
    with_patch = estimate_frame("b", obs, K, DIST, gray=gray)
    assert without is not None and without.patch is None
    assert with_patch is not None and with_patch.patch is not None
    x0, y0 = with_patch.patch.origin_px
    h, w = with_patch.patch.gray.shape
    pts = obs.image_points_px
    assert x0 <= pts[:, 0].min() and x0 + w > pts[:, 0].max() and y0 <= pts[:, 1].min() and y0 + h > pts[:, 1].max()
    np.testing.assert_array_equal(with_patch.T_board_in_cam, without.T_board_in_cam)


def test_history_drops_the_oldest() -> None:
    rng = np.random.default_rng(1)
    h = PoseHistory(2)
    for label in ("a", "b", "c"):
        est = estimate_frame(label, observation(0.05, rng), K, DIST)
        assert est is not None
        h.add(est)
    assert [f.label for f in h.frames] == ["b", "c"] and len(h) == 2


def test_corners_off_the_board_layout_are_not_this_board() -> None:
    """Markers with the board's ids in another layout (two markers swapped) give no estimate; a real view does."""
    rng = np.random.default_rng(2)
    obs = observation(0.05, rng)
    assert estimate_frame("real", obs, K, DIST) is not None
    swapped = obs.image_points_px.reshape(-1, 4, 2)[[1, 0, *range(2, len(obs.ids))]].reshape(-1, 2)
    wrong = dataclasses.replace(obs, image_points_px=swapped)
    assert estimate_frame("swapped", wrong, K, DIST) is None
    res = solve_pnp(wrong.object_points_m, wrong.image_points_px, K, DIST, covariance=False)
    assert res.rms_px > MAX_LAYOUT_RMS_FRACTION * obs.marker_px and not fits_layout(res, obs.marker_px)
    assert not fits_layout(res, None)  # the fallback marker size (20 px): still far off
