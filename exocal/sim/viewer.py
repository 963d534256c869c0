"""MuJoCo's interactive viewer on the calibration scene, to pose the arm by hand."""

from __future__ import annotations

import os

import numpy as np

from exocal.errors import ExocalError
from exocal.schema import BoardSpec


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def run_viewer(board: BoardSpec, robot_xml: str | None, hand_body: str | None, q0: list[float] | None) -> np.ndarray:
    """Open the passive viewer; returns the (n,) joint vector [rad] shown when it is closed.

    Raises ExocalError on a headless machine (no DISPLAY / WAYLAND_DISPLAY).
    """
    if not has_display():
        raise ExocalError(
            "the MuJoCo viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set): run it on a desktop "
            "session, or render the poses offscreen"
        )
    os.environ.pop("MUJOCO_GL", None)  # the viewer needs an on-screen GL context (set before mujoco loads)
    import mujoco
    import mujoco.viewer

    from exocal.sim.scene import RobotScene

    scene = RobotScene(board=board, robot_xml=robot_xml, hand_body=hand_body)
    if q0 is not None:
        scene.set_joints(q0)
    try:
        with mujoco.viewer.launch_passive(scene.model, scene.data) as v:
            while v.is_running():
                mujoco.mj_forward(scene.model, scene.data)
                v.sync()
        return scene.current_joints()
    finally:
        scene.close()
