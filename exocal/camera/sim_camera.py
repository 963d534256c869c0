"""``sim[:SCALE]``: the MuJoCo scene camera, rendering the robot at its CURRENT measured joints.

The joints come from a callable (a simulated capture passes the simulated robot's
``SimBridge.measured_q``), so each frame shows the arm exactly where the simulated
follower is when the frame is grabbed. ``SCALE`` (default 1) scales the default
1920x1080 camera (e.g. ``sim:0.5`` for a quick dry run).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np

from exocal.errors import CameraError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec, CameraIntrinsics


class SceneCamera:
    def __init__(
        self,
        joints_rad: Callable[[], Array],
        board: BoardSpec,
        mode: Literal["eye_to_hand", "eye_in_hand"] = "eye_to_hand",
        scale: float = 1.0,
        robot_xml: Path | None = None,
        hand_body: str | None = None,
    ) -> None:
        from exocal.sim import camera as simcam
        from exocal.sim.scene import RobotScene

        if not 0.05 <= scale <= 1.0:
            raise CameraError(f"camera 'sim:{scale}': expected a scale in [0.05, 1], got {scale}")
        self.name = "sim" if scale == 1.0 else f"sim:{scale:g}"
        cam = simcam.DEFAULT_CAMERA if scale == 1.0 else simcam.DEFAULT_CAMERA.scaled(scale)
        xml = None if robot_xml is None else str(robot_xml)
        self.scene: Any = RobotScene(board=board, camera=cam, mode=mode, robot_xml=xml, hand_body=hand_body)
        self._cam = cam
        self._joints = joints_rad

    @property
    def image_size(self) -> tuple[int, int]:
        return (int(self._cam.image_size[0]), int(self._cam.image_size[1]))

    def intrinsics_hint(self) -> CameraIntrinsics | None:
        return CameraIntrinsics(K=np.asarray(self._cam.K).tolist(), dist=[0.0] * 5, image_size=self.image_size)

    def grab(self) -> np.ndarray:
        return np.ascontiguousarray(self.scene.render(self._joints()))

    def close(self) -> None:
        self.scene.close()
