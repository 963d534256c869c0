"""The per-frame pooling loop of ``pool-pnp`` / ``bimanual`` (and of the pooling benchmark).

Each frame: check its size against the intrinsics, convert it to grey once, detect every arm's
board in one pass, feed each arm's :class:`~exocal.baseboard.pooled.ArmPooler`, and keep each
arm's lowest-residual frame (for the overlay picture).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from exocal.baseboard.history import FrameEstimate
from exocal.baseboard.pooled import POOLINGS, ArmPooler, ArmPoolResult
from exocal.baseboard.station import StationArm
from exocal.errors import ExocalError, InputFileError, SolveError
from exocal.schema import CameraIntrinsics
from exocal.vision.detect import CORNER_REFINE, detect_boards, to_gray


@dataclass(frozen=True)
class PoolOptions:
    """How corners are refined (``corner_refine``, see :data:`CORNER_REFINE`) and frames pooled (``pooling``)."""

    corner_refine: str = "edge"
    pooling: str = "photometric"

    def __post_init__(self) -> None:
        if self.corner_refine not in CORNER_REFINE:
            choices = ", ".join(CORNER_REFINE)
            raise ExocalError(f"`corner_refine` '{self.corner_refine}': expected one of {choices}")
        if self.pooling not in POOLINGS:
            raise ExocalError(f"`pooling` '{self.pooling}': expected one of {', '.join(POOLINGS)}")

    @property
    def keeps_patches(self) -> bool:
        """Mean-image pooling re-fits edge corners: patches are kept only with edge corners."""
        return self.corner_refine == "edge" and self.pooling != "corner_union"

    @property
    def falls_back_to_corner_union(self) -> bool:
        """A mean-image pooling asked for without edge corners: the frames' corners are pooled instead."""
        return self.pooling != "corner_union" and not self.keeps_patches


def check_image_size(image: np.ndarray, intrinsics: CameraIntrinsics, label: str, where: str) -> None:
    """Refuse a frame whose size differs from the intrinsics' ``image_size`` (``where``: the intrinsics' source)."""
    h, w = image.shape[:2]
    if (w, h) != tuple(intrinsics.image_size):
        iw, ih = intrinsics.image_size
        raise InputFileError(
            where,
            f"intrinsics are for {iw}x{ih} images but frame '{label}' is {w}x{h}: "
            "use the intrinsics of this camera mode (or scale K to this size)",
        )


def board_not_found(arm: StationArm, n_frames: int, n_off_layout: int = 0) -> str:
    """The one-line reason an arm cannot be solved: its board was in none of the frames read
    (``n_off_layout`` of them showed its ids, but not in its layout)."""
    ids = arm.board.ids
    why = (
        f"; {n_off_layout} of them show markers with its ids that do not fit its layout "
        "(another board with the same ids in view, e.g. a hand board)"
        if n_off_layout
        else ""
    )
    return (
        f"board '{arm.board.name}' of arm '{arm.name}' (ids {ids[0]}..{ids[-1]}) "
        f"was not found in any of the {n_frames} frames read{why}"
    )


@dataclass
class Tracker:
    """Per-arm poolers over one frame stream, plus the best frame image of each arm (for the overlay)."""

    arms: list[StationArm]
    intrinsics: CameraIntrinsics
    history: int = 30  # frames kept per arm
    options: PoolOptions = field(default_factory=PoolOptions)
    intrinsics_where: str = "<intrinsics>"  # where the intrinsics came from (named in a size mismatch)
    poolers: dict[str, ArmPooler] = field(init=False)
    best: dict[str, tuple[float, np.ndarray, FrameEstimate]] = field(init=False)  # arm -> (rms, image, estimate)
    n_frames: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        K, dist = np.asarray(self.intrinsics.K), np.asarray(self.intrinsics.dist)
        self.poolers = {
            a.name: ArmPooler(a.T_board_in_base, K, dist, self.history, pooling=self.options.pooling) for a in self.arms
        }
        self.best = {}

    def add(self, label: str, image: np.ndarray) -> dict[str, FrameEstimate | None]:
        """Detect every arm's board in the (H, W[, C]) ``image``; each arm's estimate (None: not seen)."""
        check_image_size(image, self.intrinsics, label, self.intrinsics_where)
        self.n_frames += 1
        specs = {a.name: a.board for a in self.arms}
        gray = to_gray(image)  # once: detection and the mean-image patches both work on it
        obs = detect_boards(gray, specs, corner_refine=self.options.corner_refine)
        out: dict[str, FrameEstimate | None] = {}
        for name, pooler in self.poolers.items():
            est = pooler.add(label, obs[name], gray if self.options.keeps_patches else None)
            out[name] = est
            if est is not None and (name not in self.best or est.rms_px < self.best[name][0]):
                self.best[name] = (est.rms_px, image, est)
        return out

    def arm(self, name: str) -> StationArm:
        for a in self.arms:
            if a.name == name:
                return a
        raise ExocalError(f"unknown arm '{name}': this tracker pools {', '.join(a.name for a in self.arms)}")

    def solve(self, name: str, top_k: int, pooling: str | None = None) -> ArmPoolResult:
        """The pooled result of arm ``name``; a :class:`SolveError` naming its board when it was never seen."""
        pooler = self.poolers[self.arm(name).name]
        if pooler.n_detected == 0:
            raise SolveError(board_not_found(self.arm(name), self.n_frames, pooler.n_off_layout))
        return pooler.solve(top_k, pooling)
