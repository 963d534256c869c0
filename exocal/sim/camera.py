"""Pinhole cameras of the simulator with exact OpenCV intrinsics.

A :class:`SimCamera` is an OpenCV pinhole (K, image size, pose of the OpenCV
camera frame in the world). MuJoCo cameras get the same projection through
``focal_pixel``/``principal_pixel``/``sensor_size`` (conventions.mj_principal_pixel)
and the frame flip of conventions.T_mjcam_from_cvcam, so an OpenCV projection of
a world point lands on the rendered pixel (verified to < 0.1 px in
tests/test_sim_convention.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from exocal.geometry import conventions, se3
from exocal.geometry.se3 import Array

#: Sensor size given to MuJoCo cameras [arbitrary length]; only its ratio to the focal length matters.
SENSOR_SIZE = (1.0, 1.0)


@dataclass(frozen=True)
class SimCamera:
    """An OpenCV pinhole camera placed in the simulated world."""

    K: np.ndarray  # (3, 3) [px]
    image_size: tuple[int, int]  # (width, height) [px]
    T_cam_in_world: np.ndarray  # (4, 4) OpenCV camera frame (x right, y down, z forward) in the world

    def scaled(self, factor: float) -> SimCamera:
        """The same camera at ``factor`` x resolution (K scaled about the pixel-centre convention)."""
        w, h = self.image_size
        size = (round(w * factor), round(h * factor))
        return SimCamera(scale_K(self.K, self.image_size, size), size, self.T_cam_in_world)


def scale_K(K: np.ndarray, size_from: tuple[int, int], size_to: tuple[int, int]) -> Array:
    """(3, 3) K [px] for the same field of view at another resolution (pixel centres at integers)."""
    sx = size_to[0] / size_from[0]
    sy = size_to[1] / size_from[1]
    K = np.asarray(K, dtype=np.float64)
    out = np.array(K, dtype=np.float64)
    out[0, 0], out[1, 1] = K[0, 0] * sx, K[1, 1] * sy
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out


def look_at(eye_m: np.ndarray, target_m: np.ndarray, up: np.ndarray | None = None) -> Array:
    """(4, 4) OpenCV camera pose at ``eye`` (3,) [m] looking at ``target`` (3,) [m], world ``up`` (default +z)."""
    eye = np.asarray(eye_m, dtype=np.float64)
    z = np.asarray(target_m, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    up_v = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    x = np.cross(z, up_v)  # image right = forward x up (y down)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return se3.make_T(np.column_stack([x, y, z]), eye)


def intrinsic_vector(K: np.ndarray, image_size: tuple[int, int]) -> Array:
    """MuJoCo ``cam_intrinsic`` (focal x, focal y, principal x, principal y) in sensor units for SENSOR_SIZE."""
    w, h = image_size
    K = np.asarray(K, dtype=np.float64)
    ppx, ppy = conventions.mj_principal_pixel(K, image_size)
    return np.array(
        [K[0, 0] * SENSOR_SIZE[0] / w, K[1, 1] * SENSOR_SIZE[1] / h, ppx * SENSOR_SIZE[0] / w, ppy * SENSOR_SIZE[1] / h]
    )


def check_K(K: np.ndarray) -> None:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or abs(K[0, 1]) > 1e-12 or not np.allclose(K[2], [0, 0, 1]):
        raise ValueError(
            f"the simulator renders zero-skew pinholes K = [[fx,0,cx],[0,fy,cy],[0,0,1]], got {K.tolist()}"
        )


def add_camera(spec_or_body: Any, name: str, cam: SimCamera) -> None:
    """Add a MuJoCo camera with exactly ``cam``'s pinhole to an ``MjSpec`` (world) or an ``MjsBody``.

    ``cam.T_cam_in_world`` is the pose in the parent body's frame when a body is given.
    """
    check_K(cam.K)
    body = spec_or_body.worldbody if isinstance(spec_or_body, mujoco.MjSpec) else spec_or_body
    T_mj = conventions.T_mjcam_from_cvcam(cam.T_cam_in_world)
    w, h = cam.image_size
    c = body.add_camera()
    c.name = name
    c.pos = T_mj[:3, 3]
    c.quat = conventions.mj_quat_wxyz_from_R(T_mj[:3, :3])
    c.resolution = [w, h]
    c.sensor_size = list(SENSOR_SIZE)
    c.focal_pixel = [float(cam.K[0, 0]), float(cam.K[1, 1])]
    c.principal_pixel = list(conventions.mj_principal_pixel(cam.K, cam.image_size))


def set_model_camera(model: Any, cam_id: int, K: np.ndarray, image_size: tuple[int, int]) -> None:
    """Give an existing compiled camera ``cam_id`` the pinhole K at ``image_size`` (runtime, no recompile)."""
    check_K(K)
    model.cam_resolution[cam_id] = image_size
    model.cam_sensorsize[cam_id] = SENSOR_SIZE
    model.cam_intrinsic[cam_id] = intrinsic_vector(K, image_size)


#: Pose of the default scene camera: in front of and to the side of the Panda, ~1.3 m from the
#: workspace centre, looking slightly down at where the hand board moves.
DEFAULT_CAMERA_EYE_M = np.array([1.31, 0.74, 0.83])
DEFAULT_CAMERA_TARGET_M = np.array([0.45, 0.05, 0.38])

#: A RealSense-like 1080p colour camera.
DEFAULT_CAMERA = SimCamera(
    K=np.array([[1398.4, 0.0, 963.7], [0.0, 1398.9, 542.3], [0.0, 0.0, 1.0]]),  # off-centre cx, cy pin the sign
    image_size=(1920, 1080),
    T_cam_in_world=look_at(DEFAULT_CAMERA_EYE_M, DEFAULT_CAMERA_TARGET_M),
)
