"""The station config and the base-board results (pool_pnp.json, bimanual.json)."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
    FiniteFloat,
    StrictBool,
)

from exocal.schema.board import BoardSpec
from exocal.schema.calibration import PoseSigma
from exocal.schema.common import ImageSize, Matrix3, Matrix4, Strict


class PoseXyzRpy(Strict):
    xyz_m: tuple[FiniteFloat, FiniteFloat, FiniteFloat]
    rpy_rad: tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class ArmConfig(Strict):
    name: str
    side: Literal["left", "right"]
    board: str | BoardSpec
    board_in_base: PoseXyzRpy
    mirror_x: StrictBool = False  # "yes", 1, "true" refused: each would silently mirror the mount


class StationConfig(Strict):
    format: Literal["exocal.station/1"]
    world: str
    arms: list[ArmConfig] = Field(min_length=1)


class PoolPnpResult(Strict):
    format: Literal["exocal.pool_pnp/1"] = "exocal.pool_pnp/1"
    exocal_version: str
    arm: str
    camera: str
    T_cam_in_base: Matrix4
    K: Matrix3
    dist: list[float]
    image_size: ImageSize
    n_frames_seen: int
    n_frames_detected: int
    n_frames_used: int
    pooled_rms_px: float
    single_frame_pos_spread_mm: float
    uncertainty: PoseSigma
    frames_used: list[str]
    T_cam_in_base_pos_err_mm: float | None = None
    T_cam_in_base_rot_err_deg: float | None = None
    warnings: list[str] = Field(default_factory=list)
    # additive (pool-pnp): inputs and diagnostics
    board: str | BoardSpec | None = None  # the base board as measured (older files: its name only)
    T_board_in_base: Matrix4 | None = None
    mirror_x: bool | None = None
    T_board_in_cam: Matrix4 | None = None
    median_marker_px: float | None = None
    uncertainty_method: str | None = None
    uncertainty_independent: PoseSigma | None = None
    #: which pooling ran: "photometric" (the rendered board fitted to the pooled frames' mean image),
    #: "mean_image" (corners re-fitted on that mean image) or "corner_union" (one PnP on all frames' corners)
    pooling_method: Literal["photometric", "mean_image", "corner_union"] | None = None


class BimanualResult(Strict):
    format: Literal["exocal.bimanual/1"] = "exocal.bimanual/1"
    exocal_version: str
    world: str
    arms: dict[str, PoolPnpResult]
    T_right_base_in_left_base: Matrix4 | None
    T_right_base_in_left_base_pos_err_mm: float | None = None
    T_right_base_in_left_base_rot_err_deg: float | None = None
    warnings: list[str] = Field(default_factory=list)
