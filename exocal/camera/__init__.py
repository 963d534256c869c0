"""Camera backends behind the :class:`~exocal.camera.base.Camera` Protocol."""

from exocal.camera.base import Camera
from exocal.camera.factory import CAMERA_SPECS, open_camera

__all__ = ["CAMERA_SPECS", "Camera", "open_camera"]
