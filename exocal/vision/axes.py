"""Frame axes drawn on a picture (``cv2.drawFrameAxes``) without OpenCV's console warning.

OpenCV 5 logs ``[ WARN:...] ... drawFrameAxes`` (to stderr, past any exocal message) when the axes' origin falls
outside the image, which happens on every overlay of a board near the image border. The picture is what counts:
the axes are drawn where they can be, and the warning is kept out of the terminal.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry import conventions
from exocal.vision.opencv_log import opencv_log_below


def draw_frame_axes(
    image_bgr: np.ndarray,
    K: ArrayLike,
    dist: ArrayLike | None,
    T_object_in_cam: ArrayLike,
    axis_length_m: float,
    thickness_px: int,
) -> None:
    """Draw the object's x (red), y (green), z (blue) axes, ``axis_length_m`` [m] long, on ``image_bgr`` in place."""
    rvec, tvec = conventions.T_to_rvec_tvec(T_object_in_cam)
    d = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
    with opencv_log_below("error"):
        cv2.drawFrameAxes(image_bgr, np.asarray(K, dtype=np.float64), d, rvec, tvec, axis_length_m, thickness_px)
