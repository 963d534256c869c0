"""``open_camera(spec)``: one string names every camera backend."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Literal

from exocal.camera.base import Camera
from exocal.errors import CameraError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec

CAMERA_SPECS = (
    "opencv:<index|path|url> (e.g. opencv:0)",
    "realsense[:serial] (needs pip install 'exocal[realsense]')",
    "folder:<dir> (images + joints.json)",
    "sim[:scale] (MuJoCo scene camera; with `sim`)",
)


KINDS = ("opencv", "realsense", "folder", "sim")


def check_camera_spec(spec: str) -> None:
    """Refuse an unknown camera spec before anything is opened."""
    kind, _, arg = spec.strip().partition(":")
    if kind not in KINDS or (kind in ("opencv", "folder") and not arg):
        raise CameraError(f"unknown camera '{spec}': expected one of {'; '.join(CAMERA_SPECS)}")


def open_camera(
    spec: str,
    *,
    sim_joints: Callable[[], Array] | None = None,
    board: BoardSpec | None = None,
    mode: Literal["eye_to_hand", "eye_in_hand"] = "eye_to_hand",
    robot_xml: Path | None = None,
    hand_body: str | None = None,
) -> Camera:
    """Open the camera ``spec`` names; ``sim`` needs ``sim_joints`` (the simulated robot's joints) and ``board``
    (and renders ``robot_xml``, a URDF/MJCF with the board on ``hand_body``, instead of the Panda when given)."""
    check_camera_spec(spec)
    kind, _, arg = spec.strip().partition(":")
    if kind == "opencv":
        from exocal.camera.opencv_camera import OpenCVCamera

        return OpenCVCamera(arg)
    if kind == "realsense":
        from exocal.camera.realsense_camera import RealSenseCamera

        return RealSenseCamera(arg or None)
    if kind == "folder":
        from exocal.camera.folder_camera import FolderCamera

        return FolderCamera(arg)
    # sim
    if sim_joints is None or board is None:
        raise CameraError("camera 'sim' renders the simulated robot: use it with `sim`")
    try:
        scale = float(arg) if arg else 1.0
    except ValueError:
        raise CameraError(f"camera '{spec}': expected sim or sim:<scale> with a number, e.g. sim:0.5") from None
    from exocal.camera.sim_camera import SceneCamera

    return SceneCamera(sim_joints, board, mode=mode, scale=scale, robot_xml=robot_xml, hand_body=hand_body)
