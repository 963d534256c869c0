"""Pydantic v2 models: the one schema of every exocal file (docs/formats.md).

Files hold metres and radians; fields in other units say so in their names
(``_mm``, ``_deg``, ``_px``). Every top-level model carries a ``format`` (or
``schema_version``) string. ``CaptureManifest`` ignores unknown fields because
docs/formats.md (capture folder) allows other tools to add them; every other model forbids them.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    FiniteFloat,
    SerializerFunctionWrapHandler,
    model_serializer,
    model_validator,
)

from exocal.geometry import se3

#: Largest translation a pose in a file may have [m]: exocal calibrates lab-scale scenes.
MAX_TRANSLATION_M = 1000.0


def _check_matrix4(m: list[list[float]]) -> list[list[float]]:
    if len(m) != 4 or any(len(row) != 4 for row in m):
        raise ValueError("expected a 4x4 matrix (list of 4 rows of 4 numbers)")
    T = np.asarray(m, dtype=np.float64)
    if not np.all(np.isfinite(T)):
        raise ValueError("expected a rigid transform of finite numbers, got NaN or infinity")
    if not se3.is_rigid(T, tol=1e-4):
        raise ValueError("expected a rigid transform: orthonormal rotation, det +1, last row [0, 0, 0, 1]")
    t_m = float(np.abs(T[:3, 3]).max())  # max-abs, not the norm: a norm of 1e300 overflows
    if not t_m <= MAX_TRANSLATION_M:
        raise ValueError(
            f"expected translations of at most {MAX_TRANSLATION_M:g} m (poses are in metres), got {t_m:.3g} m"
        )
    return m


def _check_matrix3(m: list[list[float]]) -> list[list[float]]:
    if len(m) != 3 or any(len(row) != 3 for row in m):
        raise ValueError("expected a 3x3 camera matrix")
    K = np.asarray(m, dtype=np.float64)
    if not (K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1]) and K[1, 0] == 0):
        raise ValueError("expected K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    return m


def _check_dist(d: list[float]) -> list[float]:
    if len(d) not in (4, 5, 8, 12, 14):
        raise ValueError(f"expected 4, 5, 8, 12 or 14 OpenCV distortion coefficients, got {len(d)}")
    return d


def _check_size(s: tuple[int, int]) -> tuple[int, int]:
    if s[0] <= 0 or s[1] <= 0:
        raise ValueError("expected [width, height] in pixels, both > 0")
    return s


Matrix4 = Annotated[list[list[float]], AfterValidator(_check_matrix4)]
Matrix3 = Annotated[list[list[float]], AfterValidator(_check_matrix3)]
DistCoeffs = Annotated[list[FiniteFloat], AfterValidator(_check_dist)]
ImageSize = Annotated[tuple[int, int], AfterValidator(_check_size)]
Mode = Literal["eye_to_hand", "eye_in_hand"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Lenient(BaseModel):
    model_config = ConfigDict(extra="ignore")


# --- boards --------------------------------------------------------------------------


_GRID_FIELDS = ("markers_x", "markers_y", "marker_separation_m")
_CHARUCO_FIELDS = ("squares_x", "squares_y", "square_length_m", "legacy_pattern")


def _default_ids(data: dict[str, Any]) -> list[int]:
    """ChArUco boards: 0..N-1 (OpenCV's CharucoBoard order); grid boards must list theirs."""
    if (
        data.get("kind") == "charuco"
        and isinstance(data.get("squares_x"), int)
        and isinstance(data.get("squares_y"), int)
    ):
        return list(range(data["squares_x"] * data["squares_y"] // 2))
    return []


class BoardSpec(Strict):
    """A printed board: an ArUco GridBoard (``kind="grid"``, the default) or a ChArUco board.

    Grid boards need ``markers_x``, ``markers_y``, ``marker_separation_m`` and ``ids``;
    ChArUco boards need ``squares_x``, ``squares_y``, ``square_length_m`` and may give
    ``ids`` (default 0..N-1, N = squares_x * squares_y // 2) and ``legacy_pattern``.
    Fields of the other kind are refused; dumps leave them (and ``kind`` of grid boards) out.
    """

    format: Literal["exocal.board/1"] = "exocal.board/1"
    kind: Literal["grid", "charuco"] = "grid"
    name: str | None = None
    dictionary: str
    markers_x: int | None = Field(default=None, gt=0, description="grid: markers per printed row")
    markers_y: int | None = Field(default=None, gt=0, description="grid: marker rows")
    squares_x: int | None = Field(default=None, ge=2, description="charuco: chessboard squares per printed row")
    squares_y: int | None = Field(default=None, ge=2, description="charuco: chessboard square rows")
    square_length_m: float | None = Field(default=None, gt=0, description="charuco: chessboard square edge")
    marker_length_m: float = Field(gt=0)
    marker_separation_m: float | None = Field(default=None, ge=0, description="grid: gap between markers")
    legacy_pattern: bool = Field(default=False, description="charuco: OpenCV's pre-4.6 layout of even-row boards")
    ids: list[int] = Field(
        default_factory=_default_ids,
        description="marker ids; grid: row-major, top-left first (required); charuco: default 0..N-1",
    )

    @model_validator(mode="after")
    def _fields_of_kind(self) -> BoardSpec:
        given = self.model_fields_set
        own: tuple[str, ...]
        other: tuple[str, ...]
        if self.kind == "grid":
            own, other = (*_GRID_FIELDS, "ids"), _CHARUCO_FIELDS
        else:
            own, other = ("squares_x", "squares_y", "square_length_m"), _GRID_FIELDS
        missing = [f for f in own if f not in given or getattr(self, f) is None]
        if missing:
            raise ValueError(f"a {self.kind} board needs {', '.join(missing)}")
        foreign = [f for f in other if f in given]
        if foreign:
            raise ValueError(f"{', '.join(foreign)} belong to the other board kind, not to a {self.kind} board")
        if self.square_length_m is not None and self.marker_length_m >= self.square_length_m:
            raise ValueError(
                f"marker_length_m ({self.marker_length_m}) must be smaller than "
                f"square_length_m ({self.square_length_m})"
            )
        return self

    @model_serializer(mode="wrap")
    def _drop_other_kind(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        out: dict[str, Any] = handler(self)
        for f in (*_CHARUCO_FIELDS, "kind") if self.kind == "grid" else _GRID_FIELDS:
            out.pop(f, None)
        return out


# --- intrinsics ----------------------------------------------------------------------


class CameraIntrinsics(Strict):
    """Also the file format of intrinsics given on their own (a camera's K, distortion and image size)."""

    format: Literal["exocal.intrinsics/1"] = "exocal.intrinsics/1"
    K: Matrix3
    dist: DistCoeffs = Field(default_factory=lambda: [0.0] * 5)
    image_size: ImageSize


# --- capture folder --------------------------------------------------------------------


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
    stamp: str | None = None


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


# --- pose lists ----------------------------------------------------------------------


class PoseList(Strict):
    format: Literal["exocal.poses/1"]
    robot: str
    joint_names: list[str]
    poses: list[list[FiniteFloat]]


# --- calibration.json ------------------------------------------------------------------


class PoseSigma(Strict):
    """1-sigma uncertainty of one estimated transform."""

    pos_mm: float
    rot_deg: float
    pos_xyz_mm: tuple[float, float, float]
    rot_xyz_deg: tuple[float, float, float]


class FrameResult(Strict):
    image: str
    used: bool
    rms_px: float | None = None
    n_corners: int = 0
    reject_reason: str | None = None
    n_markers_added: int = Field(default=0, description="markers recovered by refineDetectedMarkers (board-checked)")


class ModelScore(Strict):
    """One candidate solve model and how well it predicted frames left out of its fit."""

    robot: Literal["rigid", "fk_errors"]  # rigid chain, or per-pose robot FK errors
    intrinsics: str  # "given" (the capture's K fixed) or the distortion model of refined intrinsics
    board_scale: Literal["free", "fixed"]
    heldout_rms_px: float | None  # k-fold held-out reprojection RMS (None: a fold failed to solve)
    in_sample_rms_px: float
    chosen: bool


class ModelSelection(Strict):
    n_folds: int  # frame i is held out in fold i mod n_folds (of the frames used)
    summary: str  # one line: which model won, by how much
    candidates: list[ModelScore]


class VerifyThresholds(Strict):
    """Default gate of ``exocal verify`` for this calibration, derived from the calibration itself."""

    max_rms_px: float
    max_err_mm: float  # at reference_distance_m; a farther frame's limit grows with its distance
    reference_distance_m: float | None = None  # median board distance of the calibration's frames
    basis: str  # how they were derived


class CalibrationResult(Strict):
    schema_version: Literal["exocal.calibration/1"] = "exocal.calibration/1"
    exocal_version: str
    mode: Mode
    T_cam_world: Matrix4 | None = None
    T_hand_board: Matrix4 | None = None
    T_cam_hand: Matrix4 | None = None
    T_world_board: Matrix4 | None = None
    K: Matrix3
    dist: list[float]
    image_size: ImageSize
    captured_at: str | None
    n_poses_used: int
    rms_reprojection_px: float
    # errors vs the simulator's truth (None on real data), in the fields of the mode's transforms
    T_cam_world_pos_err_mm: float | None = None
    T_cam_world_rot_err_deg: float | None = None
    T_hand_board_pos_err_mm: float | None = None
    T_cam_hand_pos_err_mm: float | None = None  # eye_in_hand
    T_cam_hand_rot_err_deg: float | None = None
    T_world_board_pos_err_mm: float | None = None
    fx_err_pct: float | None = None
    board: BoardSpec
    board_scale: float = 1.0
    board_scale_sigma: float | None = None
    marker_scale: float | None = None  # grid boards: measured marker size / spec about each marker centre (None: spec)
    marker_scale_sigma: float | None = None
    uncertainty: dict[str, PoseSigma]
    intrinsics_sigma_px: dict[str, float] | None = None
    robot_fk_sigma_mm: float | None = None  # estimated FK error per pose, 1 sigma per axis (None: rigid model)
    robot_fk_sigma_deg: float | None = None
    robot_fk_sigma_joint_rad: float | None = None  # FK errors seen as joint errors, 1 sigma (needs joints)
    model_selection: ModelSelection | None = None  # None: one model was forced, or too few frames to compare
    outlier_threshold_px: float | None = None  # frames with a chain RMS above it were rejected
    verify_thresholds: VerifyThresholds | None = None
    frames: list[FrameResult]
    warnings: list[str] = Field(default_factory=list)

    @model_validator(mode="after")
    def _poses_of_the_mode(self) -> CalibrationResult:
        """The two poses of ``mode`` must be given (a null pose cannot be used or verified)."""
        need = ("T_cam_world", "T_hand_board") if self.mode == "eye_to_hand" else ("T_cam_hand", "T_world_board")
        for name in need:
            if getattr(self, name) is None:
                raise ValueError(
                    f"field '{name}': expected a 4x4 pose (mode {self.mode} needs {' and '.join(need)}), got null"
                )
        return self


# --- station config --------------------------------------------------------------------


class PoseXyzRpy(Strict):
    xyz_m: tuple[FiniteFloat, FiniteFloat, FiniteFloat]
    rpy_rad: tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class ArmConfig(Strict):
    name: str
    side: Literal["left", "right"]
    board: str | BoardSpec
    board_in_base: PoseXyzRpy
    mirror_x: bool = False


class StationConfig(Strict):
    format: Literal["exocal.station/1"]
    world: str
    arms: list[ArmConfig] = Field(min_length=1)


# --- pool-pnp / bimanual results -----------------------------------------------------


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
    board: str | None = None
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


# --- raiden-compatible export ----------------------------------------------------------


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


# --- exports for ROS (exocal export) -------------------------------------------------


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


# --- verify ---------------------------------------------------------------------------


class VerifyFrame(Strict):
    image: str
    rms_px: float | None
    err_mm: float | None
    along_ray_mm: float | None
    across_ray_mm: float | None
    rot_err_deg: float | None
    n_corners: int
    passed: bool
    reason: str | None = None


class VerifyResult(Strict):
    format: Literal["exocal.verify/1"] = "exocal.verify/1"
    exocal_version: str
    calibration: str
    capture: str
    max_rms_px: float
    max_err_mm: float
    rms_px: float | None
    median_err_mm: float | None
    max_frame_err_mm: float | None
    n_frames: int
    n_failed: int
    passed: bool
    threshold_basis: str | None = None  # where the thresholds came from (the calibration, an option, a default)
    frames: list[VerifyFrame]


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
