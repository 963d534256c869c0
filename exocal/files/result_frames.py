"""The transforms an exocal result holds, named as ROS frames (what ``exocal export`` / ``publish`` write).

Every transform is the child frame's pose in the parent frame, ``T_child_in_parent`` (4, 4) [m].
The camera child is its OPTICAL frame (OpenCV axes: x right, y down, z forward) unless the
``link`` convention is asked for: the ROS ``camera_link`` (x forward, y left, z up), whose pose
in the optical frame is :data:`T_LINK_IN_OPTICAL`.

Which transforms each result gives (parent -> child, defaults):

* ``calibration.json``, eye_to_hand: ``world`` -> ``camera_optical_frame`` (``T_cam_world``).
* ``calibration.json``, eye_in_hand: ``hand`` -> ``camera_optical_frame`` (``T_cam_hand``).
* ``pool_pnp.json``: ``<arm>_arm_base`` -> ``<camera>_optical_frame`` (``T_cam_in_base``).
* ``bimanual.json``: ``<left>_arm_base`` -> ``<camera>_optical_frame`` (the camera in the left base)
  and ``<left>_arm_base`` -> ``<right>_arm_base`` (``T_right_base_in_left_base``): a TF tree, so
  the camera has one parent. With one arm only (a partial result) the camera in that arm's base.

``parent`` replaces the root frame's name (world, hand, the arm's or the left base; refused for a partial
bimanual result without the left arm, whose root is the right base), ``child`` the camera frame's name.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ValidationError

from exocal.errors import ExocalError, InputFileError
from exocal.files.raiden import base_frame_name
from exocal.geometry import conventions, se3
from exocal.geometry.se3 import Array
from exocal.schema import BimanualResult, CalibrationResult, PoolPnpResult
from exocal.schema.json_io import declared_format, load_json, validation_message

Convention = Literal["optical", "link"]
CONVENTIONS: tuple[str, ...] = ("optical", "link")
AnyResult = CalibrationResult | PoolPnpResult | BimanualResult

#: Pose of the ROS camera_link (x forward, y left, z up) in the OpenCV optical frame: its x, y, z
#: axes are the optical (0, 0, 1), (-1, 0, 0), (0, -1, 0).
R_LINK_IN_OPTICAL = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
T_LINK_IN_OPTICAL = se3.make_T(R_LINK_IN_OPTICAL, np.zeros(3))

#: Result formats by their format / schema_version string.
RESULT_FORMATS: dict[str, type[BaseModel]] = {
    "exocal.calibration/1": CalibrationResult,
    "exocal.pool_pnp/1": PoolPnpResult,
    "exocal.bimanual/1": BimanualResult,
}


@dataclass(frozen=True)
class FrameTransform:
    parent: str
    child: str
    T_child_in_parent: Array  # (4, 4) [m]


def load_result(path: Path | str) -> AnyResult:
    """calibration.json, pool_pnp.json or bimanual.json, told apart by their format field."""
    data = load_json(path)
    tag = declared_format(data)
    if tag is None and isinstance(data, dict):  # the format field is optional in the schemas: the one that fits
        fits = [m for m in RESULT_FORMATS.values() if _validates(m, data)]
        if len(fits) == 1:
            return fits[0].model_validate(data)  # type: ignore[return-value]
    model = RESULT_FORMATS.get(str(tag))
    if model is None:
        raise InputFileError(
            path,
            f"not an exocal result: format '{tag}'; expected one of {', '.join(RESULT_FORMATS)} "
            "(calibration.json of solve, pool_pnp.json of pool-pnp, bimanual.json of bimanual)",
        )
    try:
        return model.model_validate(data)  # type: ignore[return-value]
    except ValidationError as exc:
        raise InputFileError(path, f"not a valid {model.__name__}: {validation_message(exc)}") from exc


def _validates(model: type[BaseModel], data: dict[str, object]) -> bool:
    try:
        model.model_validate(data)
    except ValidationError:
        return False
    return True


def camera_frame(camera: str, convention: Convention) -> str:
    return f"{camera}_optical_frame" if convention == "optical" else f"{camera}_link"


def _camera_pose(T_optical_in_parent: Array, convention: Convention) -> Array:
    T = np.asarray(T_optical_in_parent, dtype=np.float64)
    return T @ T_LINK_IN_OPTICAL if convention == "link" else T.copy()


def result_transforms(
    result: AnyResult,
    parent: str | None = None,
    child: str | None = None,
    convention: Convention = "optical",
) -> list[FrameTransform]:
    """The result's transforms as (parent, child, ``T_child_in_parent``), the camera first."""
    if convention not in CONVENTIONS:
        raise ExocalError(f"child convention '{convention}': expected one of {', '.join(CONVENTIONS)}")
    if isinstance(result, CalibrationResult):
        T_cam = result.T_cam_world if result.mode == "eye_to_hand" else result.T_cam_hand
        root = "world" if result.mode == "eye_to_hand" else "hand"
        if T_cam is None:
            field = "T_cam_world" if result.mode == "eye_to_hand" else "T_cam_hand"
            raise ExocalError(f"the {result.mode} calibration has no {field}: nothing to export")
        cam = child if child is not None else camera_frame("camera", convention)
        return [FrameTransform(root if parent is None else parent, cam, _camera_pose(np.asarray(T_cam), convention))]
    if isinstance(result, PoolPnpResult):
        cam = child if child is not None else camera_frame(result.camera, convention)
        T = _camera_pose(np.asarray(result.T_cam_in_base), convention)
        return [FrameTransform(base_frame_name(result.arm) if parent is None else parent, cam, T)]
    return _bimanual(result, parent, child, convention)


def _bimanual(
    result: BimanualResult, parent: str | None, child: str | None, convention: Convention
) -> list[FrameTransform]:
    left = result.world
    others = [name for name in result.arms if name != left]
    if left in result.arms:
        first = result.arms[left]
        root = base_frame_name(left) if parent is None else parent
    elif others:  # partial: only the right arm was seen
        if parent is not None:  # a script's --parent names the left base: the right one would hide under it
            raise ExocalError(
                f"--parent {parent}: the bimanual result is partial (only arm {others[0]} was seen, not the left "
                f"arm {left}), so its root is {base_frame_name(others[0])}, not the left base that --parent renames; "
                f"export it without --parent, or run pool-pnp --arm {others[0]} for a single-arm result"
            )
        first = result.arms[others[0]]
        root = base_frame_name(others[0])
    else:
        raise ExocalError("the bimanual result holds no arm: nothing to export")
    cam = child if child is not None else camera_frame(first.camera, convention)
    out = [FrameTransform(root, cam, _camera_pose(np.asarray(first.T_cam_in_base), convention))]
    if result.T_right_base_in_left_base is not None and others:
        right = base_frame_name(others[0])
        out.append(FrameTransform(root, right, np.asarray(result.T_right_base_in_left_base, dtype=np.float64)))
    return out


def xyz_quat_rpy(T_child_in_parent: Array) -> tuple[Array, Array, Array]:
    """(xyz (3,) [m], quaternion xyzw (4,) with w >= 0, fixed-axis roll-pitch-yaw (3,) [rad])."""
    T = np.asarray(T_child_in_parent, dtype=np.float64)
    return T[:3, 3].copy(), conventions.ros_quat_xyzw_from_R(T[:3, :3]), se3.R_to_rpy(T[:3, :3])
