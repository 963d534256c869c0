"""Pooled PnP over many frames of a static scene (fiducial exoskeleton base boards).

Each frame gets its own PnP (residual in px). A bounded :class:`PoseHistory` keeps the
latest frames; the ``top_k`` lowest-residual ones are pooled into ONE PnP on the union of
their corners (IPPE + LM, :func:`exocal.pnp.solve_pnp`).

Honest uncertainty: corners of the same static scene share most of their error across
frames (same board, same camera, same rendering/print defects; only sensor noise is new
each frame). A covariance that treats the ``n_frames x n_corners`` points as independent is
over-confident by up to ``sqrt(n_frames)``. :func:`pooled_solve` therefore uses a
cluster-robust (sandwich) covariance with one cluster per physical corner (marker id and
corner index): errors of one corner may be correlated arbitrarily across frames, corners
are independent of each other. With independent per-frame noise it reduces to the usual
estimate; with fully repeated errors it is ``n_frames`` times larger in variance.

Errors shared by all frames that look like a small change of the board pose (rendering,
print, detector) leave little trace in the residuals. A floor covers them: a static corner
error of :data:`STATIC_CORNER_PX` per corner, independent between corners and identical in
every frame, i.e. the covariance of ONE frame's corners at that sigma, added to the above.
The value is calibrated, not derived: the noise-free YAM render has 0.026 px RMS corner error
vs truth (0.022 px of it visible as residual) yet ~0.9 mm camera error, and 0.05 px makes the
reported sigma match the measured error there (bench/bench_pool.py: err/sigma ~1). Real rigs
add print and mount tolerances that no image can show.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import ArrayLike

from exocal import conventions, se3
from exocal.detect import BoardObservation
from exocal.errors import SolveError
from exocal.pnp import PnPResult, project, solve_pnp
from exocal.se3 import Array
from exocal.station import T_cam_in_base
from exocal.uncertainty import Sigma, propagate_pose, sigma_from_cov

#: Markers smaller than this [px] decode unreliably (720p scene cameras fail on the 3x3 board).
MIN_MARKER_PX = 20.0
#: A pooled 1-sigma camera position above this [mm] earns a warning.
WARN_SIGMA_MM = 3.0
#: Static per-corner localisation error [px, 1 sigma] that pooling frames cannot reduce.
STATIC_CORNER_PX = 0.05


@dataclass(frozen=True)
class FrameEstimate:
    """One frame's board observation and its single-frame PnP."""

    label: str
    corner_keys: np.ndarray  # (N,) int: marker_id * 4 + corner index (ArUco order)
    object_points_m: Array  # (N, 3) [m] board frame
    image_points_px: Array  # (N, 2) [px]
    pnp: PnPResult
    marker_px: float | None

    @property
    def rms_px(self) -> float:
        return self.pnp.rms_px

    @property
    def T_board_in_cam(self) -> Array:
        return self.pnp.T_board_in_cam


def estimate_frame(
    label: str, obs: BoardObservation, K: ArrayLike, dist: ArrayLike, min_markers: int = 2
) -> FrameEstimate | None:
    """Single-frame PnP of an observation; None when fewer than ``min_markers`` markers were seen."""
    if len(obs.ids) < min_markers:
        return None
    keys = (np.repeat(np.asarray(obs.ids, dtype=np.int64) * 4, 4) + np.tile(np.arange(4), len(obs.ids))).astype(
        np.int64
    )
    try:
        res = solve_pnp(obs.object_points_m, obs.image_points_px, K, dist, covariance=False)
    except SolveError:
        return None
    return FrameEstimate(label, keys, obs.object_points_m, obs.image_points_px, res, obs.marker_px)


class PoseHistory:
    """The latest ``max_size`` frame estimates (older ones drop out)."""

    def __init__(self, max_size: int = 30) -> None:
        if max_size < 1:
            raise SolveError(f"history size must be >= 1, got {max_size}")
        self.max_size = max_size
        self._frames: deque[FrameEstimate] = deque(maxlen=max_size)

    def add(self, frame: FrameEstimate) -> None:
        self._frames.append(frame)

    def clear(self) -> None:
        self._frames.clear()

    def __len__(self) -> int:
        return len(self._frames)

    @property
    def frames(self) -> list[FrameEstimate]:
        return list(self._frames)

    def top_k(self, k: int) -> list[FrameEstimate]:
        """The ``k`` lowest-residual frames (stable order for ties)."""
        if k < 1:
            raise SolveError(f"top-k must be >= 1, got {k}")
        return sorted(self._frames, key=lambda f: f.rms_px)[:k]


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


def cluster_covariance(
    T_board_in_cam: Array, obj: Array, K: Array, dist: Array, residuals_px: Array, clusters: np.ndarray
) -> Array:
    """(6, 6) cluster-robust covariance of ``[rvec, tvec]`` (sandwich, small-sample corrected)."""
    rvec, tvec = conventions.T_to_rvec_tvec(T_board_in_cam)
    _, jac = cv2.projectPoints(obj.reshape(-1, 1, 3), rvec, tvec, K, dist)
    J = jac[:, :6].reshape(-1, 2, 6)  # (N, 2, 6)
    r = np.asarray(residuals_px, dtype=np.float64).reshape(-1, 2)
    bread = np.linalg.inv(np.einsum("nij,nik->jk", J, J))
    score = np.einsum("nij,ni->nj", J, r)  # (N, 6): J_i^T r_i
    uniq, inv = np.unique(clusters, return_inverse=True)
    per_cluster = np.zeros((len(uniq), 6))
    np.add.at(per_cluster, inv, score)
    meat = per_cluster.T @ per_cluster
    g = len(uniq)
    correction = g / max(g - 6, 1)
    return correction * bread @ meat @ bread


def static_covariance(T_board_in_cam: Array, obj: Array, K: Array, dist: Array, sigma_px: float) -> Array:
    """(6, 6) covariance of ``[rvec, tvec]`` from a ``sigma_px`` error on each of the (N, 3) [m] corners once."""
    rvec, tvec = conventions.T_to_rvec_tvec(T_board_in_cam)
    _, jac = cv2.projectPoints(obj.reshape(-1, 1, 3), rvec, tvec, K, dist)
    J = jac[:, :6]
    return sigma_px**2 * np.linalg.inv(J.T @ J)


def _tangent_cov(T: Array, cov_rt: Array) -> Array:
    rvec, tvec = conventions.T_to_rvec_tvec(T)
    params = np.concatenate([rvec.ravel(), tvec.ravel()])
    return propagate_pose(lambda p: se3.T_from_rotvec_t(p[:3], p[3:]), params, cov_rt)


def pooled_solve(
    frames: Sequence[FrameEstimate], K: ArrayLike, dist: ArrayLike, static_corner_px: float = STATIC_CORNER_PX
) -> PooledPose:
    """ONE PnP (IPPE + LM) on the union of the frames' corners, with an honest covariance."""
    if not frames:
        raise SolveError("pooled PnP needs at least one frame with the board")
    Km = np.asarray(K, dtype=np.float64)
    d = np.asarray(dist, dtype=np.float64).reshape(-1)
    obj = np.concatenate([f.object_points_m for f in frames])
    img = np.concatenate([f.image_points_px for f in frames])
    keys = np.concatenate([f.corner_keys for f in frames])
    res = solve_pnp(obj, img, Km, d, covariance=True)
    if res.cov6 is None:  # pragma: no cover - asked for above
        raise SolveError("pooled PnP returned no covariance")
    cov_ind: Array = res.cov6
    cov_rt = cluster_covariance(res.T_board_in_cam, obj, Km, d, res.residuals_px, keys)
    cov_robust = _tangent_cov(res.T_board_in_cam, cov_rt)
    # never report less than the independent-corner covariance (the robust one is noisier with few clusters)
    cov_noise = cov_robust if np.trace(cov_robust[3:, 3:]) >= np.trace(cov_ind[3:, 3:]) else cov_ind
    _, first = np.unique(keys, return_index=True)
    cov_static = _tangent_cov(
        res.T_board_in_cam, static_covariance(res.T_board_in_cam, obj[first], Km, d, static_corner_px)
    )
    cov = cov_noise + cov_static
    return PooledPose(
        T_board_in_cam=res.T_board_in_cam,
        rms_px=res.rms_px,
        cov6=cov,
        cov6_independent=cov_ind,
        cov6_static=cov_static,
        n_frames=len(frames),
        n_points=len(obj),
        n_clusters=len(np.unique(keys)),
        labels=[f.label for f in frames],
    )


def cam_in_base_cov(T_board_in_base: Array, T_board_in_cam: Array, cov6_board_in_cam: Array) -> Array:
    """(6, 6) covariance of ``T_cam_in_base`` (its own tangent) from that of ``T_board_in_cam``."""
    T0 = np.asarray(T_board_in_cam, dtype=np.float64)

    def f(xi: Array) -> Array:
        T = se3.make_T(T0[:3, :3] @ se3.rotvec_to_R(xi[:3]), T0[:3, 3] + xi[3:])
        return T_cam_in_base(T_board_in_base, T)

    return propagate_pose(f, np.zeros(6), cov6_board_in_cam)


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
    n_seen: int = 0
    n_detected: int = 0
    marker_px: list[float] = field(default_factory=list)
    history: PoseHistory = field(init=False)

    def __post_init__(self) -> None:
        self.history = PoseHistory(self.history_size)

    def add(self, label: str, obs: BoardObservation) -> FrameEstimate | None:
        self.n_seen += 1
        est = estimate_frame(label, obs, self.K, self.dist, self.min_markers)
        if obs.marker_px is not None:
            self.marker_px.append(obs.marker_px)
        if est is not None:
            self.n_detected += 1
            self.history.add(est)
        return est

    def solve(self, top_k: int = 10) -> ArmPoolResult:
        if len(self.history) == 0:
            raise SolveError(f"no frame with the board among {self.n_seen} frames read")
        used = self.history.top_k(top_k)
        pooled = pooled_solve(used, self.K, self.dist)
        T = T_cam_in_base(self.T_board_in_base, pooled.T_board_in_cam)
        cov = cam_in_base_cov(self.T_board_in_base, pooled.T_board_in_cam, pooled.cov6)
        cov_ind = cam_in_base_cov(self.T_board_in_base, pooled.T_board_in_cam, pooled.cov6_independent)
        singles = [T_cam_in_base(self.T_board_in_base, f.T_board_in_cam) for f in used]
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
    rvec, tvec = conventions.T_to_rvec_tvec(T_board_in_cam)
    for u, v in np.asarray(image_points_px).reshape(-1, 2):
        cv2.circle(out, (round(u), round(v)), 4, (0, 255, 0), 1, cv2.LINE_AA)
    for u, v in project(object_points_m, T_board_in_cam, Km, d):
        cv2.drawMarker(out, (round(u), round(v)), (0, 0, 255), cv2.MARKER_CROSS, 7, 1, cv2.LINE_AA)
    cv2.drawFrameAxes(out, Km, d, rvec, tvec, axis_length_m, 2)
    return out
