"""The board renderer: texture layout, agreement with an independent warp render, and its image gradient."""

from __future__ import annotations

import numpy as np
import pytest
from synth import K_TRUE, board_image_in_camera

from exocal import boards, se3
from exocal.board_render import BoardRenderer, board_texture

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
    model = r.sharp(T_BOARD_IN_CAM) * 255.0
    # compare over the marker area and a separation's width around it (the warp render's white margin is narrower)
    bx, by = r.board_xy(T_BOARD_IN_CAM, r.cx, r.cy)
    w_m, h_m = boards.extent_m(SPEC)
    on_board = (np.abs(bx) < w_m / 2 + SPEC.marker_separation_m) & (np.abs(by) < h_m / 2 + SPEC.marker_separation_m)
    assert on_board.sum() > 0.5 * crop.size
    assert np.sqrt(np.mean((model - crop)[on_board] ** 2)) < RENDER_RMS_TOL_DN


def test_sharp_gradient_matches_shifted_renders() -> None:
    gx, gy = BoardRenderer(SPEC, ORIGIN, SHAPE, K_TRUE, np.zeros(5)).sharp_gradient(T_BOARD_IN_CAM)
    e = 0.05  # [px]: moving the principal point by +e moves the image content by +e
    for g, axis in ((gx, 0), (gy, 1)):
        Kp, Km = K_TRUE.copy(), K_TRUE.copy()
        Kp[axis, 2] += e
        Km[axis, 2] -= e
        plus = BoardRenderer(SPEC, ORIGIN, SHAPE, Kp, np.zeros(5)).sharp(T_BOARD_IN_CAM)
        minus = BoardRenderer(SPEC, ORIGIN, SHAPE, Km, np.zeros(5)).sharp(T_BOARD_IN_CAM)
        numeric = (minus - plus) / (2 * e)  # content at x comes from x - e: d/dx = -d/de
        assert np.linalg.norm(g - numeric) < GRADIENT_REL_TOL * np.linalg.norm(numeric), axis
