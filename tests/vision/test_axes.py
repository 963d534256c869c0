"""draw_frame_axes: the axes drawn, OpenCV's out-of-image warning kept off the terminal."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from exocal.geometry import conventions, se3
from exocal.vision.axes import draw_frame_axes

K = np.array([[100.0, 0, 50], [0, 100.0, 50], [0, 0, 1]])


def test_axes_in_view_are_drawn() -> None:
    img = np.zeros((100, 100, 3), np.uint8)
    draw_frame_axes(img, K, None, se3.make_T(np.eye(3), [0.0, 0.0, 1.0]), 0.2, 2)
    assert img[50, 50:65, 2].max() > 0  # the x axis (red) from the centre to the right


def test_an_origin_outside_the_image_draws_without_a_console_warning(capfd: pytest.CaptureFixture[str]) -> None:
    T_off = se3.make_T(np.eye(3), [3.0, 0.0, 1.0])  # the origin 300 px right of a 100 px image
    rvec, tvec = conventions.T_to_rvec_tvec(T_off)
    cv2.drawFrameAxes(np.zeros((100, 100, 3), np.uint8), K, np.zeros(5), rvec, tvec, 0.2, 2)
    assert "drawFrameAxes" in capfd.readouterr().err  # what OpenCV prints on its own
    import cv2.utils.logging as cvlog

    level = cvlog.getLogLevel()
    draw_frame_axes(np.zeros((100, 100, 3), np.uint8), K, None, T_off, 0.2, 2)
    assert capfd.readouterr().err == ""
    assert cvlog.getLogLevel() == level  # OpenCV's own level restored after the call


def test_holding_the_log_down_never_turns_it_up() -> None:
    """Inside a silent block (or with OPENCV_LOG_LEVEL=SILENT) the axes' block keeps OpenCV silent."""
    import cv2.utils.logging as cvlog

    from exocal.vision.opencv_log import opencv_log_below

    before = cvlog.getLogLevel()
    with opencv_log_below("silent"):
        with opencv_log_below("error"):
            assert cvlog.getLogLevel() == cvlog.LOG_LEVEL_SILENT
        assert cvlog.getLogLevel() == cvlog.LOG_LEVEL_SILENT
    assert cvlog.getLogLevel() == before
