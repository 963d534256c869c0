"""The `sim` camera renders the robot at the joints its source reports at grab time."""

import numpy as np
import pytest

from exocal import boards
from exocal.camera import open_camera
from exocal.errors import CameraError

Q_A = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
Q_B = Q_A + np.array([0.4, 0.2, 0.0, 0.3, 0.0, -0.2, 0.5])
SAME_TOL = 0.0  # identical joints render identical pixels (deterministic renderer)
MIN_CHANGED = 0.01  # a 0.4 rad move changes at least 1 % of the pixels


@pytest.mark.slow
def test_renders_at_current_joints():
    board = boards.load_board("even-larger-4x4")
    current = {"q": Q_A}
    cam = open_camera("sim:0.25", sim_joints=lambda: current["q"], board=board)
    try:
        assert cam.image_size == (480, 270)
        hint = cam.intrinsics_hint()
        assert hint is not None and tuple(hint.image_size) == (480, 270)
        a1 = cam.grab()
        a2 = cam.grab()
        current["q"] = Q_B
        b = cam.grab()
        assert a1.shape == (270, 480, 3) and a1.dtype == np.uint8
        assert np.abs(a1.astype(int) - a2.astype(int)).max() <= SAME_TOL
        changed = np.any(a1 != b, axis=2).mean()
        assert changed >= MIN_CHANGED
        assert np.array_equal(b, cam.scene.render(Q_B))
    finally:
        cam.close()


def test_bad_scale():
    board = boards.load_board("even-larger-4x4")
    with pytest.raises(CameraError, match="scale"):
        open_camera("sim:3", sim_joints=lambda: Q_A, board=board)
    with pytest.raises(CameraError, match="sim:<scale>"):
        open_camera("sim:big", sim_joints=lambda: Q_A, board=board)
