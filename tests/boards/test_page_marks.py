"""The page marks (outline, axes, id key) stay off the marker area and keep every marker detectable."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from exocal import boards
from exocal.boards import page_marks
from exocal.boards import print_page as printing
from exocal.vision import detect

DPI = 150


@pytest.mark.parametrize("name", ["even-larger-4x4", "hand-4x2", "large-6x6"])
def test_marks_leave_the_marker_area_alone_and_markers_detect(name: str) -> None:
    spec = boards.load_board(name)
    printed = printing.render_page(spec, dpi=DPI)
    page = np.array(printed.image.convert("L"))
    (bx, by), (bw, bh) = printed.board_origin_px, printed.board_size_px
    px_per_m = DPI / 0.0254
    assert np.array_equal(page[by : by + bh, bx : bx + bw] > 127, boards.board_image(spec, px_per_m) > 127)
    x0, y0, x1, y1 = page_marks.outline_box(printed.board_origin_px, printed.board_size_px, DPI)
    assert (page[y0, x0:x1] < 128).any() and (page[y1, x0:x1] < 128).any()  # the dashed outline is printed
    gap = round(1.0 * DPI / 25.4)  # 1 mm of white stays around the marker area
    ring = page[by - gap : by + bh + gap, bx - gap : bx + bw + gap].copy()
    ring[gap:-gap, gap:-gap] = 255
    assert (ring > 127).all()
    img = cv2.resize(page, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)
    obs, _ = detect.detect_board(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR), spec)
    assert sorted(obs.ids.tolist()) == sorted(spec.ids)


def test_key_is_drawn_when_there_is_room() -> None:
    spec = boards.load_board("even-larger-4x4")
    printed = printing.render_page(spec, dpi=DPI)
    page = np.array(printed.image.convert("L"))
    (_, by), (_, bh) = printed.board_origin_px, printed.board_size_px
    key_top = by + bh + round(12.0 * DPI / 25.4)
    key_rows = page[key_top : key_top + round(page_marks.KEY_MM * DPI / 25.4)]
    assert (key_rows < 128).sum() > 1000  # the key's grid, ids and axes
