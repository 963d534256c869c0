"""The raiden-compatible calibration_results.json (its field names are raiden's)."""

from __future__ import annotations

from typing import Literal

from exocal.schema.common import Strict


class RaidenIntrinsics(Strict):
    camera_matrix: list[list[float]]
    distortion_coeffs: list[float]
    image_size: tuple[int, int]
    source: str


class RaidenExtrinsics(Strict):
    rotation_matrix: list[list[float]]
    translation_vector: list[float]
    reference_frame: str


class RaidenCamera(Strict):
    type: Literal["exoskeleton"] = "exoskeleton"
    intrinsics: RaidenIntrinsics
    num_poses_used: int
    extrinsics: RaidenExtrinsics


class RaidenBimanualTransform(Strict):
    right_base_to_left_base: list[list[float]]


class RaidenCalibrationResults(Strict):
    version: str
    timestamp: str
    coordinate_frame: str
    cameras: dict[str, RaidenCamera]
    quality_metrics: dict[str, float | int | str | None]
    bimanual_transform: RaidenBimanualTransform | None
