"""The JSON export of a result's transforms (`exocal export --to json`)."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
)

from exocal.schema.common import Strict


class TransformRecord(Strict):
    """One transform of an export: the child frame's pose in the parent frame (``T_child_in_parent``)."""

    parent: str
    child: str
    xyz_m: tuple[float, float, float]
    quat_xyzw: tuple[float, float, float, float]
    rpy_rad: tuple[float, float, float]  # fixed-axis roll (x), pitch (y), yaw (z), as in URDF/ROS


class TransformExport(Strict):
    """``exocal export --to json``: the transforms a robot stack loads (quaternions x, y, z, w)."""

    format: Literal["exocal.transforms/1"] = "exocal.transforms/1"
    exocal_version: str
    source: str
    child_convention: Literal["optical", "link"]
    transforms: list[TransformRecord] = Field(min_length=1)
