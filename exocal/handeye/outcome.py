"""What the hand-eye solve takes and gives: :class:`SolveOptions` in, :class:`SolveOutcome` out.

``SolveOutcome`` holds the chosen model's solution with its residual statistics (the fitted model's RMS
and the rigid chain's), uncertainty, per-frame verdicts, the model selection and the warnings.
:func:`exocal.handeye.pipeline.solve_chain` builds it. Pure data: no solving here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from exocal.estimation.uncertainty import Sigma
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye import model_blend
from exocal.handeye.chain import RefinedStats, RefineResult
from exocal.handeye.model_candidates import Candidate, Selection
from exocal.handeye.outliers import OutlierRule
from exocal.schema import VerifyThresholds


@dataclass(frozen=True)
class SolveOptions:
    mode: str = "eye_to_hand"
    K_hint: Array | None = None  # (3, 3)
    dist_hint: Array | None = None  # (5,)
    # None in the next four: chosen by held-out prediction (exocal.handeye.model_selection)
    fix_intrinsics: bool | None = None  # True: keep K_hint; False: refine it
    dist_model: str | None = None  # distortion model of refined intrinsics (intrinsics.DIST_MODELS)
    model_fk_errors: bool | None = None  # per-pose robot FK deviations (True) or the rigid chain (False)
    #: the FK-error model's deviation prior: "joints" (needs the joints and the robot model) or "hand_pose"
    #: (None: both scored when the joints are known, else hand_pose)
    fk_prior: str | None = None
    estimate_board_scale: bool = False  # True: the print scale is free (else chosen, unless fixed below)
    board_scale: float | None = None  # fixed measured scale
    assume_exact_board: bool = False  # fixed at 1
    min_corners: int = 8
    use_frames: Sequence[int] | None = None
    reject_outliers: bool = True
    force: bool = False  # return an unusable solve (with a warning) instead of raising
    estimate_marker_scale: bool = True  # marker size vs pitch (exocal.handeye.marker_scale), grid boards
    max_iterations: int | None = None  # iteration cap of each all-frames joint solve (None: each solver's default)


@dataclass
class FrameOutcome:
    index: int
    n_corners: int
    used: bool
    rms_px: float | None = None  # rigid-chain prediction (robot FK as measured): the outlier verdict, verify's gate
    fk_corrected_rms_px: float | None = None  # FK-error model, used frames: with the frame's estimated deviation
    pnp_rms_px: float | None = None
    reject_reason: str | None = None
    n_markers_added: int = 0  # markers refineDetectedMarkers recovered (checked against the board)


@dataclass
class SolveOutcome(RefinedStats):
    """The solved chain. The camera and the board are each rigidly fixed to a *mount*, the frame
    named by :meth:`mounts`: eye_to_hand ``T_cam_in_mount = T_cam_in_world`` and
    ``T_board_in_mount = T_board_in_hand``; eye_in_hand ``T_cam_in_mount = T_cam_in_hand`` and
    ``T_board_in_mount = T_board_in_world``."""

    mode: str
    T_cam_in_mount: Array  # (4, 4) [m] camera in its mount (world: eye_to_hand, hand: eye_in_hand)
    T_board_in_mount: Array  # (4, 4) [m] board in its mount (hand: eye_to_hand, world: eye_in_hand)
    K: Array
    dist: Array
    board_scale: float
    board_scale_sigma: float | None
    sigma_cam_in_mount: Sigma
    sigma_board_in_mount: Sigma
    intrinsics_sigma: dict[str, float]
    refined: RefineResult
    frames: list[FrameOutcome]
    used: list[int]  # frame indices in the final solve
    closed_form: handeye.ChainEstimate
    T_board_in_cam_pnp: dict[int, Array]
    intrinsics_rms_px: float | None
    n_markers_dropped: int = 0  # markers inconsistent with their own frame's PnP (detection glitches)
    fk_test_F: float | None = None  # F statistic of the per-frame excess of the rigid chain over free PnP
    fk_sigma_pos_mm: float | None = None  # estimated robot FK error per pose (1 sigma per axis)
    fk_sigma_rot_deg: float | None = None
    fk_sigma_joint_rad: float | None = None  # with joint positions: the estimated joint-space sigma
    model: Candidate | None = None  # the model of the final fit
    selection: Selection | None = None  # held-out scores of the candidates (None: too few frames or one model)
    selection_frames: list[int] | None = None  # the frames the selection scored on (before the final outlier check)
    outlier_rule: OutlierRule | None = None
    verify_thresholds: VerifyThresholds | None = None  # the default gate of verify for this calibration
    marker_scale: float | None = None  # measured marker size / spec, about each marker's centre (None: as spec)
    marker_scale_sigma: float | None = None
    fk_corrected_rms_px: float | None = None  # FK-error model: RMS with each frame's estimated deviation applied
    warnings: list[str] = field(default_factory=list)

    @property
    def mounts(self) -> tuple[str, str]:
        """(frame the camera is fixed to, frame the board is fixed to): ("world", "hand") or ("hand", "world")."""
        return ("world", "hand") if self.mode == "eye_to_hand" else ("hand", "world")

    @property
    def fk_weight(self) -> float | None:
        """The FK-error fit's weight in a blended result (None: the chosen model alone)."""
        return None if self.selection is None or self.selection.blend is None else self.selection.blend.fk_weight

    @property
    def model_label(self) -> str:
        """The result's model in words: the chosen candidate's, or the blend's (model_blend)."""
        if self.selection is not None and self.selection.blend is not None:
            return model_blend.label(self.selection.blend)
        return self.model.label if self.model is not None else "-"

    @property
    def rms_px(self) -> float:
        """RMS [px] of the fitted model over the used corners: under the FK-error model with each frame's
        estimated deviation applied (the model's own in-sample residual), else the rigid chain's."""
        return self.chain_rms_px if self.fk_corrected_rms_px is None else self.fk_corrected_rms_px

    @property
    def chain_rms_px(self) -> float:
        """RMS [px] of the rigid-chain prediction over the used corners (robot FK as measured, no per-pose
        corrections): what the calibration predicts for a new pose, and what verify checks."""
        return self.refined.rms_px
