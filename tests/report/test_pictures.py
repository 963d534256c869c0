"""Picture writers: files written atomically with their verdicts; summary panels (no pixel asserts)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from exocal.geometry import se3
from exocal.report import pictures
from exocal.report.summary import summary_image
from exocal.report.verdict import Verdict


def test_write_png_returns_the_verdict_and_writes_the_banner(tmp_path: Path) -> None:
    img = np.full((200, 300, 3), 128, np.uint8)
    v = Verdict("WARN", ("RMS 1.5 px (warn > 1, fail > 2 px)",))
    assert pictures.write_png(tmp_path / "a.png", img, v) is v
    back = cv2.imread(str(tmp_path / "a.png"))
    assert back is not None and back.shape[1] == 300 and back.shape[0] > 200
    assert [p.name for p in tmp_path.iterdir()] == ["a.png"]


def test_outline_is_visible_at_1000_px() -> None:
    for w in (640, 1920, 3840):
        assert pictures.outline_px(w) * 1000 / w >= 3 - 1e-9


def test_summary_has_four_panels_with_and_without_a_camera_pose() -> None:
    det = np.full((540, 960, 3), 90, np.uint8)
    T = se3.make_T(se3.rpy_to_R([2.0, 0.1, 0.3]), [1.3, 0.7, 0.83])
    boards = np.array([[0.5, 0.0, 0.4], [0.6, 0.1, 0.5]])
    a = summary_image(det, ["000.png", "001.png"], [0.1, 5.0], [True, False], 1.0, T, boards, T, "T", ["x"])
    b = summary_image(det, ["000.png"], [None], [False], None, None, boards, None, "T", ["no pose"])
    assert a.shape == b.shape == (1040, 1600, 3)


def test_board_view_draws_without_a_pose() -> None:
    img = np.full((480, 640, 3), 90, np.uint8)
    pts = np.array([[300.0, 200.0], [340.0, 200.0], [340.0, 240.0], [300.0, 240.0]])
    out = pictures.board_view(img, pts, ["caption"])
    assert out.shape == img.shape and not np.array_equal(out, img)
    assert np.array_equal(img, np.full((480, 640, 3), 90, np.uint8))  # input untouched
