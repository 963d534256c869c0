"""Measured edges of rendered board images: markers and ChArUco squares come out at their spec size."""

from __future__ import annotations

import numpy as np
import pytest
from board_images import grid_spec

from exocal import boards
from exocal.boards import edge_measure
from exocal.errors import BoardError

PX_PER_M = 4000.0  # 0.25 mm per pixel: a 25 mm square is 100 px


def test_measure_marker_edges_px_on_known_image() -> None:
    spec = grid_spec(2, 0.01)
    px_per_m = 5000.0  # 50 px markers, 5 px gaps
    img = boards.board_image(spec, px_per_m)
    edges = edge_measure.measure_marker_edges_px(img, spec, px_per_m)
    np.testing.assert_array_equal(edges, np.full((4, 2), 50.0))
    img[:, :3] = 255  # clip the left border of the left markers
    assert edge_measure.measure_marker_edges_px(img, spec, px_per_m)[0, 0] == 47.0


def test_charuco_squares_and_markers_measure_their_spec_length() -> None:
    spec = boards.load_board("charuco-a4-6x8-25mm")
    img = boards.board_image(spec, PX_PER_M)
    squares = edge_measure.measure_square_edges_px(img, spec, PX_PER_M)
    n_black = int(spec.squares_x or 0) * int(spec.squares_y or 0) - len(spec.ids)
    assert squares.shape == (n_black, 2)
    np.testing.assert_allclose(squares, float(spec.square_length_m or 0.0) * PX_PER_M, atol=1.0)
    markers = edge_measure.measure_marker_edges_px(img, spec, PX_PER_M)
    assert markers.shape == (len(spec.ids), 2)
    np.testing.assert_allclose(markers, spec.marker_length_m * PX_PER_M, atol=1.0)


def test_blank_marker_is_reported_by_board_name() -> None:
    spec = grid_spec(2, 0.01)
    img = np.full_like(boards.board_image(spec, 5000.0), 255)
    with pytest.raises(BoardError, match=r"board 'big': marker 0 did not render"):
        edge_measure.measure_marker_edges_px(img, spec, 5000.0)


def test_board_label_names_unnamed_specs() -> None:
    assert edge_measure.board_label(grid_spec(2, 0.01)) == "'big'"
    assert edge_measure.board_label(grid_spec(2, 0.01).model_copy(update={"name": None})) == "(unnamed BoardSpec)"
