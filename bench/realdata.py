"""Real-data evaluation: k-fold cross-validation of hand-eye fits on one capture folder.

Reusable: ``evaluate(capture_dir, options)`` returns the :class:`Metrics` of exocal's solve
(``solve_chain`` with ``options``) on that capture; ``load_detections`` + ``cross_validate``
score any fitter on the SAME detections (the rigid-chain baseline and OpenCV's closed forms
live in :mod:`bench.realdata_baselines`).

Every fitter maps (detections, training frames) to a :class:`Fit`: camera pose ``T_A`` and board
pose ``T_C`` in their fixed frames (eye_to_hand: ``T_cam_in_world``, ``T_board_in_hand``), K, dist
and the board print scale. Scores:

* in-sample RMS [px]: fit on all frames, RMS over every corner of every detected frame;
  also the mean difference between each frame's own PnP pose and the chain's (industrial_calibration's
  bars: the board-centre position [mm] and the rotation [deg]);
* held-out RMS [px]: k folds of interleaved frames (frame i in fold i % k), fit on the others, predict
  the held-out corners through the chain; one RMS over all held-out corners;
* held-out 3D error [mm]: the held-out board pose predicted by the chain vs that frame's own PnP (under
  the fold's K, dist and board scale): distance of the board centre, and the mean distance over all
  board corners; and the rotation difference [deg].
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exocal.geometry import se3
from exocal.geometry.kinematics import RobotModel
from exocal.geometry.se3 import Array
from exocal.handeye import closed_form as handeye
from exocal.handeye.marker_scale import printed_points
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

ROOT = Path(__file__).resolve().parents[1]


def find_realdata(root: Path = ROOT) -> Path:
    """``<repo>/../shared/realdata`` (CI clones main with a copy of shared/ beside it).

    In a git worktree the repository is the main checkout, so its ``../shared`` is tried too;
    ``EXOCAL_REALDATA`` overrides both. Returns the first candidate that exists (else the first).
    """
    candidates = [Path(os.environ["EXOCAL_REALDATA"])] if os.environ.get("EXOCAL_REALDATA") else []
    candidates.append(root.parent / "shared" / "realdata")
    try:
        common = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--path-format=absolute", "--git-common-dir"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        candidates.append(Path(common).parent.parent / "shared" / "realdata")
    except (OSError, subprocess.SubprocessError):
        pass
    return next((c for c in candidates if c.is_dir()), candidates[0])


REALDATA = find_realdata()
ABB = REALDATA / "industrial_calibration_charuco_abb"
K_FOLDS = 4


@dataclass(frozen=True)
class Detections:
    """One capture's board observations per frame (None: not detected) and what the fits need."""

    label: str
    mode: str
    obs: list[BoardObservation | None]
    T_hand_in_world: list[Array]  # per frame (4, 4)
    image_size: tuple[int, int]
    K_given: Array | None  # (3, 3) from capture.json, or None
    dist_given: Array | None  # (5,) or None (zeros then)
    joint_positions: list[Array | None] = field(default_factory=list)
    #: the robot's kinematic model (None: not known), passed to the solve as `exocal solve` does for a capture of
    #: a known robot: with the joints it shapes the FK-error model's prior in joint space
    robot: RobotModel | None = None

    @property
    def n(self) -> int:
        return len(self.obs)

    @property
    def detected(self) -> list[int]:
        return [i for i, o in enumerate(self.obs) if o is not None]

    def B(self, i: int) -> Array:
        return handeye.chain_motion(self.T_hand_in_world[i], self.mode)


@dataclass(frozen=True)
class Fit:
    T_A: Array
    T_C: Array
    K: Array
    dist: Array
    board_scale: float = 1.0
    used: list[int] | None = None  # frames the fit kept (None: all it was given)
    model_rms_px: float | None = None  # the fitted model's own residual over the kept frames (FK-error model:
    # with the per-pose deviations); None: the rigid chain's, as scored here
    marker_scale: float | None = None  # grid marker corners: measured marker size / spec (None: as spec)


Fitter = Callable[[Detections, list[int]], Fit]


def mount_poses(x: Any) -> tuple[Array, Array]:
    """(camera in its mount, board in its mount) of a solve outcome or a closed-form estimate, under
    either naming (``T_cam_in_mount`` / ``T_board_in_mount``, or the earlier ``T_A`` / ``T_C``)."""
    if hasattr(x, "T_cam_in_mount"):
        return x.T_cam_in_mount, x.T_board_in_mount
    return x.T_A, x.T_C


@dataclass
class Metrics:
    method: str
    detections: str
    n_frames: int  # frames with a detection (all of them are scored)
    n_used: int  # frames the fit on all frames kept (exocal may reject outliers)
    in_sample_rms_px: float  # fit on all frames, RMS over every corner of every detected frame
    in_sample_used_rms_px: float  # the same over the frames the fit kept (rigid-chain prediction)
    in_sample_pnp_pos_mm: float  # mean over frames: board centre, chain vs the frame's PnP
    in_sample_pnp_rot_deg: float
    heldout_rms_px: float
    heldout_centre_mm: float  # mean over held-out frames
    heldout_centre_median_mm: float
    heldout_corner_mm: float  # mean over held-out frames of the mean corner distance
    heldout_rot_deg: float
    heldout_centre_max_mm: float
    notes: str = ""
    in_sample_model_rms_px: float | None = None  # the fitted model's own residual, kept frames (`rms_reprojection_px`)

    @property
    def ic_rms_px(self) -> float:
        """industrial_calibration's residual figure, sqrt(ceres cost / residual count), of the frames kept:
        ceres' cost is half the sum of squares and counts x and y apart, so it is half the corner RMS."""
        return self.in_sample_used_rms_px / 2.0


def folds(frames: Sequence[int], k: int = K_FOLDS) -> list[list[int]]:
    """Interleaved folds: the j-th listed frame goes to fold j % k."""
    return [list(frames[j::k]) for j in range(k)]


def board_points(o: BoardObservation, fit: Fit) -> Array:
    """(N, 3) [m] the observation's board points as the fit says they are printed: its measured marker size
    (grid marker corners, as :func:`exocal.handeye.result.board_points` predicts them), then its print scale."""
    return printed_points(o.object_points_m, o.board.kind, fit.marker_scale, fit.board_scale)


def predicted_board_in_cam(det: Detections, fit: Fit, i: int) -> Array:
    return se3.invert(fit.T_A) @ det.B(i) @ fit.T_C


def _frame_errors(det: Detections, fit: Fit, i: int) -> tuple[Array, float, float, float]:
    """Residuals (N, 2) [px] and the 3D errors (centre [mm], mean corner [mm], rotation [deg]) of frame i."""
    o = det.obs[i]
    assert o is not None
    obj = board_points(o, fit)
    T_pred = predicted_board_in_cam(det, fit, i)
    res = o.image_points_px - pnp.project(obj, T_pred, fit.K, fit.dist)
    T_pnp = pnp.solve_pnp(obj, o.image_points_px, fit.K, fit.dist, covariance=False).T_board_in_cam
    centre_mm = float(np.linalg.norm(T_pred[:3, 3] - T_pnp[:3, 3]) * 1000.0)
    corner_mm = float(
        np.mean(np.linalg.norm(se3.transform_points(T_pred, obj) - se3.transform_points(T_pnp, obj), axis=1)) * 1000.0
    )
    rot_deg = float(np.degrees(se3.rotation_angle_rad(T_pred[:3, :3].T @ T_pnp[:3, :3])))
    return res, centre_mm, corner_mm, rot_deg


def _rms(res: list[Array]) -> float:
    r = np.concatenate(res)
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))


def cross_validate(det: Detections, fitter: Fitter, method: str, k: int = K_FOLDS, notes: str = "") -> Metrics:
    frames = det.detected
    full = fitter(det, frames)
    ins = [_frame_errors(det, full, i) for i in frames]
    held_res: list[Array] = []
    centre, corner, rot = [], [], []
    for fold in folds(frames, k):
        fit = fitter(det, [i for i in frames if i not in fold])
        for i in fold:
            res, c, m, r = _frame_errors(det, fit, i)
            held_res.append(res)
            centre.append(c)
            corner.append(m)
            rot.append(r)
    used = set(frames if full.used is None else full.used)
    return Metrics(
        method=method,
        detections=det.label,
        n_frames=len(frames),
        n_used=len(used),
        in_sample_rms_px=_rms([e[0] for e in ins]),
        in_sample_used_rms_px=_rms([e[0] for i, e in zip(frames, ins, strict=True) if i in used]),
        in_sample_pnp_pos_mm=float(np.mean([e[1] for e in ins])),
        in_sample_pnp_rot_deg=float(np.mean([e[3] for e in ins])),
        heldout_rms_px=_rms(held_res),
        heldout_centre_mm=float(np.mean(centre)),
        heldout_centre_median_mm=float(np.median(centre)),
        heldout_corner_mm=float(np.mean(corner)),
        heldout_rot_deg=float(np.mean(rot)),
        heldout_centre_max_mm=float(np.max(centre)),
        notes=notes,
        in_sample_model_rms_px=full.model_rms_px,
    )


# --- exocal's solve ------------------------------------------------------------------


def exocal_fitter(options: SolveOptions | None = None) -> Fitter:
    """``solve_chain`` with ``options`` (default: exocal's defaults) and the capture's K / dist hints."""
    base = options or SolveOptions()

    def fit(det: Detections, train: list[int]) -> Fit:
        opts = dataclasses.replace(
            base,
            mode=det.mode,
            K_hint=det.K_given if base.K_hint is None else base.K_hint,
            dist_hint=det.dist_given if base.dist_hint is None else base.dist_hint,
            use_frames=train,
        )
        out = solve_chain(det.obs, det.T_hand_in_world, det.image_size, opts, det.joint_positions or None, det.robot)
        return Fit(*mount_poses(out), out.K, out.dist, out.board_scale, list(out.used), out.rms_px, out.marker_scale)

    return fit


def evaluate(
    capture_dir: Path | str = ABB, options: SolveOptions | None = None, detector: str = "exocal", k: int = K_FOLDS
) -> Metrics:
    """exocal's solve (``options``, default: the defaults) on ``capture_dir``, k-fold cross-validated."""
    det = load_detections(capture_dir, detector)
    return cross_validate(det, exocal_fitter(options), "exocal" if options is None else "exocal (options)", k)


# --- detections ------------------------------------------------------------------------

#: ``detector`` choices of :func:`load_detections`.
DETECTORS = ("exocal", "opencv-charuco", "markers")


def load_detections(capture_dir: Path | str, detector: str = "exocal") -> Detections:
    """Detect the board in every frame of a capture folder.

    ``exocal``: exocal's own detection of the capture's board (``detect_board``, as ``exocal solve``);
    ``opencv-charuco``: OpenCV's CharucoDetector corners (ChArUco boards only);
    ``markers``: the ArUco marker corners of a ChArUco board (exocal's marker detection).
    """
    from bench import realdata_detect
    from exocal.files.capture_folder import load_capture

    if detector not in DETECTORS:
        raise ValueError(f"unknown detector {detector!r}: expected one of {', '.join(DETECTORS)}")
    cap = load_capture(capture_dir)
    cam, frames = cap.manifest.camera, cap.manifest.frames
    return Detections(
        label=detector,
        mode=cap.manifest.mode,
        obs=realdata_detect.observations(cap.folder, detector),
        T_hand_in_world=list(cap.T_hand_in_world),
        image_size=(int(cam.image_size[0]), int(cam.image_size[1])),
        K_given=None if cam.K is None else np.asarray(cam.K, dtype=np.float64),
        dist_given=None if cam.dist is None else np.asarray(cam.dist, dtype=np.float64),
        joint_positions=[None if f.joint_positions is None else np.asarray(f.joint_positions) for f in frames],
        robot=_built_in_robot(cap.manifest.robot.model if cap.manifest.robot is not None else None),
    )


def _built_in_robot(name: str | None) -> RobotModel | None:
    """The built-in model capture.json's robot.model names, as `exocal solve` takes it (None: not one)."""
    from exocal.geometry import kinematics

    return kinematics.get_robot_model(name) if name in kinematics.ROBOT_MODELS else None
