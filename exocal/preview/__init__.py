"""Live preview core: per-frame detection stats, pose-diversity coverage, the annotated frame (no I/O)."""

from exocal.preview.coverage import Coverage, CoverageSummary
from exocal.preview.stats import FrameStats, frame_stats

__all__ = ["Coverage", "CoverageSummary", "FrameStats", "frame_stats"]
