"""The registry of every file format (``exocal schema`` exports their JSON Schemas to docs/schema/).

The models live by concept: board, capture, calibration, station, raiden, exports, verify (common:
shared types and bases).
"""

from __future__ import annotations

from pydantic import BaseModel

from exocal.schema.board import BoardSpec
from exocal.schema.calibration import CalibrationResult
from exocal.schema.capture import CameraIntrinsics, CaptureManifest, GroundTruth, PoseList
from exocal.schema.exports import TransformExport
from exocal.schema.raiden import RaidenCalibrationResults
from exocal.schema.station import BimanualResult, PoolPnpResult, StationConfig
from exocal.schema.verify import VerifyResult

#: Every file format, for ``exocal schema`` (JSON Schema export to docs/schema/).
FILE_MODELS: dict[str, type[BaseModel]] = {
    "board": BoardSpec,
    "intrinsics": CameraIntrinsics,
    "capture": CaptureManifest,
    "ground_truth": GroundTruth,
    "poses": PoseList,
    "calibration": CalibrationResult,
    "station": StationConfig,
    "pool_pnp": PoolPnpResult,
    "bimanual": BimanualResult,
    "calibration_results_raiden": RaidenCalibrationResults,
    "verify": VerifyResult,
    "transforms": TransformExport,
}
