"""The processor keeps coverage across frames and draws both pictures."""

from __future__ import annotations

import numpy as np
from board_images import K, board_pose, synthetic_image

from exocal import boards
from exocal.preview.live import PreviewProcessor


def test_processor_accumulates_and_reports() -> None:
    spec = boards.load_board("coarse-3x3-arm1")
    rng = np.random.default_rng(3)
    p = PreviewProcessor(spec, K, np.zeros(5))
    frames = [p.process(synthetic_image([(spec, board_pose(x, t))], rng)) for x, t in [(-0.05, 0.4), (0.05, -0.4)]]
    last = frames[-1]
    assert [f.index for f in frames] == [0, 1]
    assert last.coverage.summary().frames == 2
    assert last.annotated_bgr.shape == (600, 800, 3) and last.coverage_bgr.ndim == 3
    d = last.as_dict(intrinsics_known=True)
    assert d["frame"] == 1 and d["stats"]["n_markers"] == len(spec.ids)  # type: ignore[index]
    assert d["intrinsics"] == "known"
