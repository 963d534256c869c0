"""The one schema: pydantic v2 models of every file exocal reads or writes, and their JSON I/O.

Every layer above :mod:`exocal.geometry` may import it. ``json_io`` loads models (errors name the
file and field) and saves them atomically (temp file, then rename).
"""

from exocal.schema.board import (
    BoardSpec,
)
from exocal.schema.calibration import (
    CalibrationResult,
    FrameResult,
    ModelBlend,
    ModelScore,
    ModelSelection,
    PoseSigma,
    VerifyThresholds,
)
from exocal.schema.capture import (
    CameraInfo,
    CameraIntrinsics,
    CaptureManifest,
    FrameRecord,
    GroundTruth,
    PoseList,
    RobotInfo,
)
from exocal.schema.common import (
    DistCoeffs,
    ImageSize,
    Lenient,
    Matrix3,
    Matrix4,
    Mode,
    Strict,
)
from exocal.schema.exports import (
    TransformExport,
    TransformRecord,
)
from exocal.schema.models import (
    FILE_MODELS,
)
from exocal.schema.raiden import (
    RaidenBimanualTransform,
    RaidenCalibrationResults,
    RaidenCamera,
    RaidenExtrinsics,
    RaidenIntrinsics,
)
from exocal.schema.station import (
    ArmConfig,
    BimanualResult,
    PoolPnpResult,
    PoseXyzRpy,
    StationConfig,
)
from exocal.schema.verify import (
    VerifyFrame,
    VerifyResult,
)

__all__ = [
    "FILE_MODELS",
    "ArmConfig",
    "BimanualResult",
    "BoardSpec",
    "CalibrationResult",
    "CameraInfo",
    "CameraIntrinsics",
    "CaptureManifest",
    "DistCoeffs",
    "FrameRecord",
    "FrameResult",
    "GroundTruth",
    "ImageSize",
    "Lenient",
    "Matrix3",
    "Matrix4",
    "Mode",
    "ModelBlend",
    "ModelScore",
    "ModelSelection",
    "PoolPnpResult",
    "PoseList",
    "PoseSigma",
    "PoseXyzRpy",
    "RaidenBimanualTransform",
    "RaidenCalibrationResults",
    "RaidenCamera",
    "RaidenExtrinsics",
    "RaidenIntrinsics",
    "RobotInfo",
    "StationConfig",
    "Strict",
    "TransformExport",
    "TransformRecord",
    "VerifyFrame",
    "VerifyResult",
    "VerifyThresholds",
]
