"""Capture folders and their inputs: camera intrinsics, capture.json, ground truth, pose lists."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import (
    Field,
    FiniteFloat,
    field_validator,
)

from exocal.schema.board import BoardSpec
from exocal.schema.common import DistCoeffs, ImageSize, Lenient, Matrix3, Matrix4, Mode, Strict


class CameraIntrinsics(Strict):
    """Also the file format of intrinsics given on their own (a camera's K, distortion and image size)."""

    format: Literal["exocal.intrinsics/1"] = "exocal.intrinsics/1"
    K: Matrix3
    dist: DistCoeffs = Field(default_factory=lambda: [0.0] * 5)
    image_size: ImageSize


class CameraInfo(Lenient):
    name: str | None = None
    image_size: ImageSize
    K: Matrix3 | None = None
    dist: DistCoeffs | None = None


class RobotInfo(Lenient):
    """The robot of a capture. Optional fields beyond SPEC 4's ``model``/``joint_names`` (all explicit):

    * ``description``, ``base_link``, ``hand_link``: the URDF/MJCF file the FK of ``joint_positions``
      comes from (a path relative to the capture folder, or absolute) and the two links of the chain.
    * ``pose_source``: where ``T_hand_in_world`` came from: ``"fk"`` (the model's FK of the measured
      joints) or ``"tf"`` (the robot's TF tree, from ``tf_parent_frame`` to ``tf_child_frame``).
    """

    model: str
    joint_names: list[str] | None = None
    description: str | None = None
    base_link: str | None = None
    hand_link: str | None = None
    pose_source: Literal["fk", "tf"] | None = None
    tf_parent_frame: str | None = None
    tf_child_frame: str | None = None


class FrameRecord(Lenient):
    image: str
    T_hand_in_world: Matrix4 | None = None
    joint_positions: list[FiniteFloat] | None = None
    stamp: str | None = None  # ISO-8601 (SPEC 4), kept as written

    @field_validator("stamp")
    @classmethod
    def _iso_8601(cls, v: str | None) -> str | None:
        if v is None or not v.strip():  # an empty stamp is no stamp
            return None
        t = v.strip()
        t = t[:-1] + "+00:00" if t[-1] in "Zz" else t  # Python 3.10's fromisoformat takes no Z
        try:
            datetime.fromisoformat(t.replace("t", "T", 1) if len(t) > 10 and t[10] == "t" else t)
        except ValueError:
            raise ValueError(f"expected an ISO-8601 time like 2026-12-12T10:00:00Z, got {v!r}") from None
        return v


class CaptureManifest(Lenient):
    format: Literal["exocal.capture/1"]
    mode: Mode
    board: str | BoardSpec
    camera: CameraInfo
    robot: RobotInfo | None = None
    frames: list[FrameRecord]


class GroundTruth(Strict):
    """``ground_truth.json`` written by the simulator beside ``capture.json``."""

    format: Literal["exocal.ground_truth/1"] = "exocal.ground_truth/1"
    mode: Mode
    T_cam_in_world: Matrix4 | None = None
    T_board_in_hand: Matrix4 | None = None
    T_cam_in_hand: Matrix4 | None = None
    T_board_in_world: Matrix4 | None = None
    K: Matrix3
    dist: DistCoeffs
    board_scale: float = 1.0


class PoseList(Strict):
    format: Literal["exocal.poses/1"]
    robot: str
    joint_names: list[str]
    poses: list[list[FiniteFloat]]
