"""calibration.json: the hand-eye result, its per-frame records, model selection and verify gate."""

from __future__ import annotations

from typing import Literal

from pydantic import (
    Field,
    model_validator,
)

from exocal.schema.board import BoardSpec
from exocal.schema.common import ImageSize, Matrix3, Matrix4, Mode, Strict


class PoseSigma(Strict):
    """1-sigma uncertainty of one estimated transform."""

    pos_mm: float
    rot_deg: float
    pos_xyz_mm: tuple[float, float, float]
    rot_xyz_deg: tuple[float, float, float]


class FrameResult(Strict):
    image: str
    used: bool
    rms_px: float | None = Field(
        default=None,
        description="RMS [px] of this frame under the fitted model (FK-error model, used frames: with the "
        "frame's estimated FK deviation applied; else through the rigid chain)",
    )
    chain_rms_px: float | None = Field(
        default=None,
        description="RMS [px] of this frame through the rigid chain with the robot FK as measured (no per-pose "
        "correction): what the outlier verdict and verify's gate use",
    )
    n_corners: int = 0
    reject_reason: str | None = None
    n_markers_added: int = Field(default=0, description="markers recovered by refineDetectedMarkers (board-checked)")
    image_sha256: str | None = Field(
        default=None,
        description="SHA-256 (hex) of the image file: verify refuses held-out frames the solve was fitted on "
        "(null: not recorded)",
    )


class ModelScore(Strict):
    """One candidate solve model and how well it predicted frames left out of its fit."""

    robot: Literal["rigid", "fk_errors"]  # rigid chain, or per-pose robot FK errors
    fk_prior: Literal["hand_pose", "joints"] | None = Field(
        default=None,
        description="fk_errors only (null for rigid; also null in files written before exocal recorded it): the "
        "prior of the per-pose deviations, per hand-pose axis or in the joints (sigma_q^2 J J^T); with the "
        "recorded joints of a known robot both are scored, the joint-space one first, else hand_pose only",
    )
    intrinsics: str  # "given" (the capture's K fixed) or the distortion model of refined intrinsics
    board_scale: Literal["free", "fixed"]
    heldout_rms_px: float | None  # k-fold held-out reprojection RMS (None: a fold failed to solve)
    in_sample_rms_px: float  # the fitted model's own residual (fk_errors: with the per-pose FK deviations)
    in_sample_chain_rms_px: float | None = None  # the rigid-chain prediction of the same fit (robot FK as measured)
    chosen: bool

    @model_validator(mode="after")
    def _prior_of_the_fk_model_only(self) -> ModelScore:
        if self.robot == "rigid" and self.fk_prior is not None:
            raise ValueError(f"fk_prior {self.fk_prior!r} given for a rigid-chain candidate: expected null")
        return self


class ModelBlend(Strict):
    """The result blends the rigid-chain and the per-pose FK-error fits of one intrinsics and print-scale choice:
    each parameter goes ``fk_errors_weight`` of the way from the rigid fit's to the FK-error fit's."""

    intrinsics: str  # of both fits, as in ModelScore
    board_scale: Literal["free", "fixed"]
    fk_prior: Literal["hand_pose", "joints"] | None = None  # the FK-error fit's, as in ModelScore (null: not recorded)
    fk_errors_weight: float = Field(ge=0.0, le=1.0, description="weight of the FK-error fit (rigid: 1 - this)")
    heldout_rms_px: float  # the blend's k-fold held-out reprojection RMS, same folds as the candidates
    weights_tried: list[float]  # FK-error weights scored (0: the rigid fit alone, 1: the FK-error fit alone)
    heldout_rms_px_tried: list[float]  # held-out RMS [px] of each weight tried


class ModelSelection(Strict):
    n_folds: int  # frame i is held out in fold i mod n_folds (of the frames used)
    summary: str  # one line: which model won, by how much
    candidates: list[ModelScore]
    blend: ModelBlend | None = None  # None: the result is the chosen candidate alone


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
    rms_reprojection_px: float = Field(
        description="RMS reprojection error [px] of all used corners under the fitted model (per-pose FK-error "
        "model: with each frame's estimated FK deviation applied)"
    )
    rms_chain_px: float | None = Field(
        default=None,
        description="RMS [px] of all used corners through the rigid chain with the robot FK as measured (no "
        "per-pose corrections): what the calibration predicts for a new pose; equals rms_reprojection_px under "
        "the rigid model",
    )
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
    robot_fk_sigma_joint_rad: float | None = None  # FK errors seen as joint errors, 1 sigma (the joint-space prior)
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
