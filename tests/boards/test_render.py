"""The board renderer: texture layout, agreement with an independent warp render, and its image gradient."""

from __future__ import annotations

import numpy as np
import pytest
from synth import K_TRUE, board_image_in_camera

from exocal import boards
from exocal.boards.render import SUPERSAMPLE, BoardRenderer, blur_samples, board_texture
from exocal.geometry import se3

SPEC = boards.load_board("coarse-3x3-arm1")
T_BOARD_IN_CAM = se3.make_T(se3.rpy_to_R([np.pi - 0.55, 0.05, 0.2]), [0.05, -0.02, 1.2])
ORIGIN = (940, 460)
SHAPE = (130, 150)  # (h, w) around the board
#: RMS difference [DN] from the 8x supersampled warp render of tests/synth (measured 2.6 DN: both integrate
#: the print over each pixel, by different means; the texture's pre-filter adds ~1/3 px of smoothing).
RENDER_RMS_TOL_DN = 4.0
#: Relative error of the analytic image gradient against differences of shifted renders (measured 9-10 %:
#: the texture's slopes are interpolated half a texel apart, a slight extra smoothing).
GRADIENT_REL_TOL = 0.15


def test_texture_maps_board_corners_to_their_texels() -> None:
    tex, A = board_texture(SPEC, texel_m=SPEC.marker_length_m / 40)
    # the first marker's top-left corner (board -x, +y): black texel inside it, white outside
    c = boards.geometry(SPEC).corners_by_id[SPEC.ids[0]][0]
    u, v, _ = A @ [c[0], c[1], 1.0]
    assert tex[int(v + 1), int(u + 1)] < 0.1 and tex[int(v - 1), int(u - 1)] > 0.9
    width_m = boards.extent_m(SPEC)[0] + SPEC.marker_length_m  # marker area + half a marker of white each side
    assert tex.shape[1] == pytest.approx(width_m / (SPEC.marker_length_m / 40), abs=1)


def test_render_agrees_with_an_independent_warp_render() -> None:
    ref = board_image_in_camera(SPEC, T_BOARD_IN_CAM, K_TRUE, ss=8)[..., 0].astype(float)
    y0, x0 = ORIGIN[1], ORIGIN[0]
    crop = ref[y0 : y0 + SHAPE[0], x0 : x0 + SHAPE[1]]
    r = BoardRenderer(SPEC, ORIGIN, SHAPE, K_TRUE, np.zeros(5))
    model = r.render(T_BOARD_IN_CAM) * 255.0
    # compare over the marker area and a separation's width around it (the warp render's white margin is narrower)
    bx, by = r.board_xy(T_BOARD_IN_CAM, r.cx, r.cy)
    w_m, h_m = boards.extent_m(SPEC)
    on_board = (np.abs(bx) < w_m / 2 + SPEC.marker_separation_m) & (np.abs(by) < h_m / 2 + SPEC.marker_separation_m)
    assert on_board.sum() > 0.5 * crop.size
    assert np.sqrt(np.mean((model - crop)[on_board] ** 2)) < RENDER_RMS_TOL_DN


def test_gradient_matches_shifted_renders() -> None:
    # d model / d (normalised content position): moving the principal point by +e px moves the content by
    # +e px, i.e. by e / f in normalised coordinates
    for blur_px in (0.0, 0.5):
        r = BoardRenderer(SPEC, ORIGIN, SHAPE, K_TRUE, np.zeros(5))
        gx, gy = (r.pixels(g, blur_px) for g in r.gradient_samples(T_BOARD_IN_CAM))  # as the photometric fit uses it
        e = 0.05
        for g, axis in ((gx, 0), (gy, 1)):
            Kp, Km = K_TRUE.copy(), K_TRUE.copy()
            Kp[axis, 2] += e
            Km[axis, 2] -= e
            plus = BoardRenderer(SPEC, ORIGIN, SHAPE, Kp, np.zeros(5)).render(T_BOARD_IN_CAM, blur_px)
            minus = BoardRenderer(SPEC, ORIGIN, SHAPE, Km, np.zeros(5)).render(T_BOARD_IN_CAM, blur_px)
            numeric = (minus - plus) / (2 * e / K_TRUE[axis, axis])  # content at n came from n - e / f
            assert np.linalg.norm(g - numeric) < GRADIENT_REL_TOL * np.linalg.norm(numeric), (blur_px, axis)


def test_blur_has_the_variance_asked_for_even_below_a_pixel() -> None:
    r = BoardRenderer(SPEC, ORIGIN, SHAPE, K_TRUE, np.zeros(5))
    impulse = np.zeros((SHAPE[0] * SUPERSAMPLE, SHAPE[1] * SUPERSAMPLE), dtype=np.float32)
    impulse[impulse.shape[0] // 2, impulse.shape[1] // 2] = 1.0
    x = (np.arange(impulse.shape[1]) - impulse.shape[1] // 2) / SUPERSAMPLE  # [px]
    for sigma in (0.1, 0.3, 0.7):
        row = blur_samples(impulse, sigma * SUPERSAMPLE).sum(axis=0)
        assert np.sum(row * x**2) / np.sum(row) == pytest.approx(sigma**2, rel=1e-3)
    assert r.pixels(impulse, 0.0).sum() == pytest.approx(1.0 / SUPERSAMPLE**2, rel=1e-5)  # area mean keeps energy
