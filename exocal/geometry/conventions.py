"""The one place where OpenCV's and MuJoCo's conventions meet exocal's.

* OpenCV rvec/tvec of ``solvePnP`` = ``T_object_in_cam``.
* OpenCV camera frame (x right, y down, z forward) vs MuJoCo camera frame
  (x right, y up, looking along -z): ``R_cv = R_mj @ diag(1, -1, -1)``.
* MuJoCo quaternions are (w, x, y, z); ROS quaternions are (x, y, z, w).
* MuJoCo pinhole: ``principal_pixel = [(W-1)/2 - cx, (H-1)/2 - cy]``.
* OpenCV's GridBoard object frame (origin at the top-left corner of the first
  marker, x right, y down, z into the print) vs the exocal board frame
  (origin at the centre of the marker area, y up, z out of the print). OpenCV's
  CharucoBoard object frame is the same with the chessboard's top-left corner as
  origin (and the chessboard area's centre as exocal's origin).

Pure numpy: this module never imports mujoco.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry import se3
from exocal.geometry.se3 import Array

#: Flips between an OpenCV camera frame and a MuJoCo camera frame.
CV_FROM_MJ_CAMERA = np.diag([1.0, -1.0, -1.0])


def rvec_tvec_to_T(rvec: ArrayLike, tvec: ArrayLike) -> Array:
    """OpenCV (rvec (3,) [rad], tvec (3,) [m]) -> ``T_object_in_cam``."""
    return se3.T_from_rotvec_t(np.asarray(rvec, dtype=np.float64).reshape(3), np.asarray(tvec).reshape(3))


def T_to_rvec_tvec(T_object_in_cam: ArrayLike) -> tuple[Array, Array]:
    """``T_object_in_cam`` -> OpenCV (rvec (3, 1), tvec (3, 1))."""
    r, t = se3.T_to_rotvec_t(T_object_in_cam)
    return r.reshape(3, 1), t.reshape(3, 1)


def T_cvcam_from_mjcam(T_mjcam_in_world: ArrayLike) -> Array:
    """Pose of the OpenCV camera frame from the pose of a MuJoCo camera frame."""
    T = np.array(T_mjcam_in_world, dtype=np.float64)
    T[:3, :3] = T[:3, :3] @ CV_FROM_MJ_CAMERA
    return T


def T_mjcam_from_cvcam(T_cvcam_in_world: ArrayLike) -> Array:
    """Pose of the MuJoCo camera frame from the pose of an OpenCV camera frame."""
    return T_cvcam_from_mjcam(T_cvcam_in_world)  # the flip is its own inverse


def ros_quat_xyzw_from_R(R: ArrayLike) -> Array:
    """ROS (tf2, URDF tools, easy_handeye) quaternion order x, y, z, w, with w >= 0."""
    q_wxyz = se3.R_to_quat_wxyz(R)  # w >= 0 already
    return q_wxyz[[1, 2, 3, 0]]


def mj_quat_wxyz_from_R(R: ArrayLike) -> Array:
    return se3.R_to_quat_wxyz(R)


def mj_principal_pixel(K: ArrayLike, image_size: tuple[int, int]) -> tuple[float, float]:
    """MuJoCo camera ``principal_pixel`` for an OpenCV K and (width, height) [px]."""
    K = np.asarray(K, dtype=np.float64)
    w, h = image_size
    return (w - 1) / 2.0 - float(K[0, 2]), (h - 1) / 2.0 - float(K[1, 2])


def T_cvboard_in_board(width_m: float, height_m: float) -> Array:
    """Pose of OpenCV's GridBoard (or CharucoBoard) object frame in the exocal board frame.

    ``width_m``/``height_m`` are the extents of the marker area (ChArUco: chessboard area) [m].
    """
    return se3.make_T(np.diag([1.0, -1.0, -1.0]), [-width_m / 2.0, height_m / 2.0, 0.0])
