"""One live frame in, the annotated frame, its numbers and the updated coverage out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exocal.geometry.se3 import Array
from exocal.preview import draw
from exocal.preview.coverage import Coverage
from exocal.preview.stats import FrameStats, frame_stats
from exocal.schema import BoardSpec


@dataclass(frozen=True)
class PreviewFrame:
    index: int
    stats: FrameStats
    coverage: Coverage
    annotated_bgr: np.ndarray  # (H, W, 3) uint8
    coverage_bgr: np.ndarray  # (h, w, 3) uint8

    def as_dict(self, intrinsics_known: bool) -> dict[str, object]:
        return {
            "frame": self.index,
            "stats": self.stats.as_dict(),
            "lines": draw.stats_lines(self.stats),
            "coverage": self.coverage.summary().as_dict(),
            "intrinsics": "known" if intrinsics_known else "guessed (focal = image width): distance is approximate",
        }


class PreviewProcessor:
    """Keeps the coverage between frames; :meth:`process` handles one frame."""

    def __init__(self, spec: BoardSpec, K: Array, dist: Array, corner_refine: str = "subpix") -> None:
        self.spec = spec
        self.K = np.asarray(K, dtype=np.float64)
        self.dist = np.asarray(dist, dtype=np.float64).reshape(-1)
        self.corner_refine = corner_refine
        self.coverage = Coverage()
        self.count = 0

    def process(self, image_bgr: np.ndarray) -> PreviewFrame:
        stats = frame_stats(image_bgr, self.spec, self.K, self.dist, self.corner_refine)
        self.coverage = self.coverage.add(stats)
        frame = PreviewFrame(
            self.count,
            stats,
            self.coverage,
            draw.annotate_frame(image_bgr, stats, self.K, self.dist, axis_length_m=0.5 * _board_size_m(self.spec)),
            draw.coverage_image(self.coverage, stats),
        )
        self.count += 1
        return frame


def _board_size_m(spec: BoardSpec) -> float:
    from exocal import boards

    w, h = boards.extent_m(spec)
    return float(min(w, h))
