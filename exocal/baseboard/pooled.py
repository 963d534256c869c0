"""Pooled PnP over many frames of a static scene (fiducial exoskeleton base boards).

Each frame gets its own PnP (residual in px). A bounded :class:`PoseHistory` keeps the
latest frames; the ``top_k`` lowest-residual ones are pooled into ONE board pose.

How frames are pooled (``pooling``, :func:`pooled_solve`), best first:

* ``photometric`` (default): the frames' images are averaged (:mod:`exocal.mean_image`), the
  corners re-fitted on the mean image give a PnP pose, and that pose is refined by fitting the
  rendered board to the mean image's pixels (:mod:`exocal.photometric`);
* ``mean_image``: the PnP on the mean image's corners;
* ``corner_union``: ONE PnP on the union of the frames' corners (IPPE + LM).

Each falls back to the next when it cannot run. The covariance is :mod:`exocal.pool_covariance`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike

from exocal import boards
from exocal.baseboard.covariance import cam_in_base_cov, corner_cluster_covariance, static_covariance
from exocal.baseboard.history import FrameEstimate, PoseHistory, estimate_frame
from exocal.baseboard.mean_image import MeanImageCorners, mean_image_corners
from exocal.baseboard.photometric import PhotometricFit, fit_board_pose
from exocal.baseboard.station import T_cam_in_base
from exocal.errors import SolveError
from exocal.estimation.uncertainty import Sigma, sigma_from_cov
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.vision.axes import draw_frame_axes
from exocal.vision.detect import BoardObservation
from exocal.vision.pnp import PnPResult, pnp_covariance, project, rvec_tvec_cov_to_tangent, solve_pnp

#: Markers smaller than this [px] decode unreliably (720p scene cameras fail on the 3x3 board).
MIN_MARKER_PX = 20.0
#: A pooled 1-sigma camera position above this [mm] earns a warning.
WARN_SIGMA_MM = 3.0
#: How frames are pooled (see :func:`pooled_solve`), best first.
POOLINGS = ("photometric", "mean_image", "corner_union")
#: Static per-corner localisation error [px, 1 sigma] that pooling frames cannot reduce, by pooling
#: method; "sharp": the mean image's corners when the photometric fit found the image sharp
#: (calibrated on the YAM sim, see :mod:`exocal.pool_covariance`).
STATIC_CORNER_PX = {"corner_union": 0.05, "mean_image": 0.05, "photometric": 0.005, "sharp": 0.0}
#: A photometric pose that moves a corner further than this [px] from the corner PnP is not trusted.
MAX_PHOTOMETRIC_SHIFT_PX = 1.0
#: Below this fitted blur [px] edge corners are unbiased (no neighbouring edge reaches their profiles) and the
#: mean image's corners are kept: on the sharp sim renders they are closer than the photometric fit.
PHOTOMETRIC_MIN_BLUR_PX = 0.15


@dataclass(frozen=True)
class PooledPose:
    T_board_in_cam: Array  # (4, 4) [m]
    rms_px: float
    cov6: Array  # (6, 6) reported covariance (cluster-robust), tangent [rot rad, pos m] of T_board_in_cam
    cov6_independent: Array  # (6, 6) the same assuming every pooled corner independent (over-confident)
    cov6_static: Array  # (6, 6) the static floor (STATIC_CORNER_PX on each physical corner once)
    n_frames: int
    n_points: int
    n_clusters: int
    labels: list[str]
    method: str = "corner_union"  # which pooling ran (see pooled_solve)
    photometric: PhotometricFit | None = None  # the photometric fit, when one ran (also when its blur was too small)
    noise_model: str = "corners"  # the noise part of cov6: "corners" (cluster-robust) or "pixels" (photometric fit)
    static_corner_px: float = 0.0  # the static floor used [px per corner]


def _mean_image_points(
    frames: Sequence[FrameEstimate], obj: Array, keys: np.ndarray
) -> tuple[MeanImageCorners, Array] | None:
    """The frames' mean-image corners and their (N, 3) [m] object points, or None without patches."""
    patches = [f.patch for f in frames if f.patch is not None]
    if len(frames) < 2 or len(patches) != len(frames):
        return None
    labels = [f.label for f in frames]
    mi = mean_image_corners(labels, [f.corner_keys for f in frames], [f.image_points_px for f in frames], patches)
    if mi is None:
        return None
    by_key = dict(zip(keys.tolist(), obj, strict=True))
    return mi, np.array([by_key[k] for k in mi.corner_keys.tolist()])


def _photometric(mi: MeanImageCorners, board: BoardSpec, res: PnPResult, K: Array, d: Array) -> PhotometricFit | None:
    """The photometric pose on the mean image, or None when it did not converge or strayed from the corners."""
    fit = fit_board_pose(mi.mean_gray, mi.origin_px, res.T_board_in_cam, K, d, board)
    if not fit.converged or not np.all(np.isfinite(fit.T_board_in_cam)):
        return None
    obj = np.asarray(boards.geometry(board).points)
    shift = project(obj, fit.T_board_in_cam, K, d) - project(obj, res.T_board_in_cam, K, d)
    if np.max(np.linalg.norm(shift, axis=1)) > MAX_PHOTOMETRIC_SHIFT_PX:
        return None
    return fit


def pooled_solve(
    frames: Sequence[FrameEstimate],
    K: ArrayLike,
    dist: ArrayLike,
    pooling: str = "photometric",
    static_corner_px: float | None = None,
) -> PooledPose:
    """ONE pooled board pose in the camera, with an honest covariance.

    ``pooling`` (see :data:`POOLINGS`): ``corner_union`` is one PnP (IPPE + LM) on the union of the
    frames' corners; ``mean_image`` one PnP on the corners re-fitted on the frames' mean image
    (:mod:`exocal.mean_image`); ``photometric`` refines that pose by fitting the rendered board to
    the mean image (:mod:`exocal.photometric`). Each falls back to the next in :data:`POOLINGS` when
    it cannot run (no image patches kept, frames that disagree, a photometric fit that did not
    converge or found too little blur to be worth it): :attr:`PooledPose.method` says which ran.
    """
    if pooling not in POOLINGS:
        raise SolveError(f"unknown pooling '{pooling}': expected one of {', '.join(POOLINGS)}")
    if not frames:
        raise SolveError("pooled PnP needs at least one frame with the board")
    Km = np.asarray(K, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    obj = np.concatenate([f.object_points_m for f in frames])
    img = np.concatenate([f.image_points_px for f in frames])
    keys = np.concatenate([f.corner_keys for f in frames])
    labels, n_frames, method = [f.label for f in frames], len(frames), "corner_union"
    mean = _mean_image_points(frames, obj, keys) if pooling != "corner_union" else None
    if mean is not None:
        mi, obj = mean
        img, keys, labels, n_frames, method = mi.image_points_px, mi.corner_keys, mi.labels, mi.n_frames, "mean_image"
    res = solve_pnp(obj, img, Km, d, covariance=False)
    T, residuals, fit = res.T_board_in_cam, res.residuals_px, None
    if mean is not None and pooling == "photometric":
        board = next(f.patch.board for f in frames if f.patch is not None)
        fit = _photometric(mi, board, res, Km, d)
        if fit is not None and fit.blur_px >= PHOTOMETRIC_MIN_BLUR_PX:
            T, method = fit.T_board_in_cam, "photometric"
            residuals = img - project(obj, T, Km, d)
    if method == "photometric" and fit is not None:  # (fit is not None: for the type checker)
        cov_ind = cov_noise = fit.cov6
    else:
        cov_ind = pnp_covariance(T, obj, Km, d, residuals)
        cov_robust = rvec_tvec_cov_to_tangent(T, corner_cluster_covariance(T, obj, Km, d, residuals, keys))
        # never report less than the independent-corner covariance (the robust one is noisier with few clusters)
        cov_noise = cov_robust if np.trace(cov_robust[3:, 3:]) >= np.trace(cov_ind[3:, 3:]) else cov_ind
    _, first = np.unique(keys, return_index=True)
    sharp = method == "mean_image" and fit is not None  # the fit found too little blur to bias edge corners
    floor = STATIC_CORNER_PX["sharp" if sharp else method] if static_corner_px is None else static_corner_px
    cov_static = rvec_tvec_cov_to_tangent(T, static_covariance(T, obj[first], Km, d, floor))
    return PooledPose(
        T_board_in_cam=T,
        rms_px=float(np.sqrt(np.mean(np.sum(residuals**2, axis=1)))),
        cov6=cov_noise + cov_static,
        cov6_independent=cov_ind,
        cov6_static=cov_static,
        n_frames=n_frames,
        n_points=len(obj),
        n_clusters=len(np.unique(keys)),
        labels=labels,
        method=method,
        photometric=fit,
        noise_model="pixels" if method == "photometric" else "corners",
        static_corner_px=floor,
    )


def position_spread_mm(Ts: Sequence[Array]) -> float:
    """RMS distance [mm] of the (N, 4, 4) poses' positions from their mean (0 for one pose)."""
    if len(Ts) < 2:
        return 0.0
    p = np.asarray([np.asarray(T)[:3, 3] for T in Ts])
    return float(np.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))) * 1000.0)


@dataclass
class ArmPoolResult:
    """Everything ``pool-pnp`` reports for one arm."""

    T_cam_in_base: Array  # (4, 4) [m]
    pooled: PooledPose
    sigma: Sigma  # 1-sigma of T_cam_in_base (mm, deg)
    sigma_independent: Sigma  # what an independent-corner covariance would claim
    single_T_cam_in_base: list[Array]  # (4, 4) [m] per used frame, same order as pooled.labels
    spread_mm: float  # RMS spread of the per-frame camera positions (used frames)


@dataclass
class ArmPooler:
    """Per-arm accounting: frames seen / detected, the history, and the pooled solve."""

    T_board_in_base: Array  # (4, 4) [m]
    K: Array  # (3, 3)
    dist: Array  # (n,)
    history_size: int = 30
    min_markers: int = 2
    pooling: str = "photometric"  # see pooled_solve; all but corner_union keep image patches
    n_seen: int = 0
    n_detected: int = 0
    n_off_layout: int = 0  # frames with enough of the board's ids whose corners did not fit its layout
    marker_px: list[float] = field(default_factory=list)
    history: PoseHistory = field(init=False)

    def __post_init__(self) -> None:
        self.history = PoseHistory(self.history_size)

    def add(self, label: str, obs: BoardObservation, gray: np.ndarray | None = None) -> FrameEstimate | None:
        """Account for one frame's observation; ``gray`` (H, W) keeps a patch for mean-image pooling."""
        self.n_seen += 1
        keep = gray if self.pooling != "corner_union" else None
        est = estimate_frame(label, obs, self.K, self.dist, self.min_markers, keep)
        if obs.marker_px is not None:
            self.marker_px.append(obs.marker_px)
        if est is not None:
            self.n_detected += 1
            self.history.add(est)
        elif obs.n_corners >= 4 * self.min_markers:
            self.n_off_layout += 1
        return est

    def solve(self, top_k: int = 10, pooling: str | None = None) -> ArmPoolResult:
        """The pooled result of the ``top_k`` lowest-residual frames (``pooling`` overrides the pooler's)."""
        if len(self.history) == 0:
            raise SolveError(f"no frame with the board among {self.n_seen} frames read")
        used = self.history.top_k(top_k)
        pooled = pooled_solve(used, self.K, self.dist, pooling or self.pooling)
        T = T_cam_in_base(self.T_board_in_base, pooled.T_board_in_cam)
        cov = cam_in_base_cov(self.T_board_in_base, pooled.T_board_in_cam, pooled.cov6)
        cov_ind = cam_in_base_cov(self.T_board_in_base, pooled.T_board_in_cam, pooled.cov6_independent)
        pooled_labels = set(pooled.labels)
        singles = [T_cam_in_base(self.T_board_in_base, f.T_board_in_cam) for f in used if f.label in pooled_labels]
        return ArmPoolResult(
            T, pooled, sigma_from_cov(cov), sigma_from_cov(cov_ind), singles, position_spread_mm(singles)
        )

    @property
    def median_marker_px(self) -> float | None:
        return float(np.median(self.marker_px)) if self.marker_px else None

    def warnings(self, result: ArmPoolResult | None, image_height_px: int | None = None) -> list[str]:
        """Plain-language warnings: tiny markers, large uncertainty (1080p suggested below 1080 rows)."""
        out = []
        m = self.median_marker_px
        if m is not None and m < MIN_MARKER_PX:
            out.append(
                f"markers are only {m:.0f} px (need ~{MIN_MARKER_PX:.0f} px to decode reliably; 720p scene cameras "
                "fail on the 3x3 board): use 1080p, move the camera closer or print a larger board"
            )
        if result is not None and result.sigma.pos_mm > WARN_SIGMA_MM:
            out.append(
                f"camera position uncertainty is {result.sigma.pos_mm:.1f} mm (1 sigma), more than a few mm: "
                "the board is small in the image; a closer camera"
                + (
                    ", a larger board or 1080p"
                    if image_height_px is not None and image_height_px < 1080
                    else " or a larger board"
                )
                + " would help"
            )
        return out


def draw_overlay(
    image_bgr: np.ndarray,
    K: ArrayLike,
    dist: ArrayLike,
    T_board_in_cam: Array,
    object_points_m: Array,
    image_points_px: Array,
    axis_length_m: float,
) -> np.ndarray:
    """Copy of the image with the board axes, detected corners (green) and reprojected corners (red)."""
    out = image_bgr.copy() if image_bgr.ndim == 3 else cv2.cvtColor(image_bgr, cv2.COLOR_GRAY2BGR)
    Km = np.asarray(K, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64)
    for u, v in np.asarray(image_points_px).reshape(-1, 2):
        cv2.circle(out, (round(u), round(v)), 4, (0, 255, 0), 1, cv2.LINE_AA)
    for u, v in project(object_points_m, T_board_in_cam, Km, d):
        cv2.drawMarker(out, (round(u), round(v)), (0, 0, 255), cv2.MARKER_CROSS, 7, 1, cv2.LINE_AA)
    draw_frame_axes(out, Km, d, T_board_in_cam, axis_length_m, 2)
    return out
