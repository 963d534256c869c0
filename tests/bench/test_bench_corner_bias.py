"""bench/bench_corner_bias.py's yardsticks: edge offsets, edges facing a neighbour, exact views."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark lives in bench/, beside the package

from bench import bench_corner_bias as cb  # noqa: E402
from exocal import boards  # noqa: E402
from exocal.geometry import se3  # noqa: E402

K = np.array([[1400.0, 0.0, 640.0], [0.0, 1400.0, 360.0], [0.0, 0.0, 1.0]])
#: A clean exact view (area-integrated print, no blur, no noise) of 60 px markers: the detector's
#: corners sit within this of the truth on average along every edge (measured: ~0.001 px).
CLEAN_EDGE_TOL_PX = 0.01


def _view() -> np.ndarray:
    # the print faces the camera: board z towards it (a half turn about x), then a small tilt
    return se3.make_T(se3.rpy_to_R([np.pi + 0.15, -0.1, 0.05]), [0.01, -0.005, 0.75])


def test_edge_offsets_of_a_grown_quad_are_the_growth_along_each_normal() -> None:
    spec = boards.load_board("even-larger-4x4")
    ids = np.asarray(spec.ids[:3])
    truth = cb.true_corners_px(spec, ids, _view(), K).reshape(-1, 4, 2)
    centre = truth.mean(axis=1, keepdims=True)
    for grow_px in (0.1, -0.05):
        # each edge moves outward by grow_px: a square's corners move by grow_px * sqrt(2) along the diagonal
        unit = (truth - centre) / np.linalg.norm(truth - centre, axis=2, keepdims=True)
        off, side = cb.edge_offsets_px(truth + grow_px * np.sqrt(2.0) * unit, truth)
        assert np.allclose(off, grow_px, atol=0.02 * abs(grow_px))  # perspective: the quads are near squares
        assert np.all((side > 40) & (side < 80))


def test_a_4x4_grid_has_48_edges_facing_a_neighbour() -> None:
    spec = boards.load_board("even-larger-4x4")
    inner = cb.facing_neighbour(spec, np.asarray(spec.ids))
    assert inner.shape == (16, 4)
    # corners 2 each, the 8 other border markers 3 each, the 4 centre markers 4 each
    assert inner.sum() == 4 * 2 + 8 * 3 + 4 * 4
    assert sorted(inner.sum(axis=1).tolist()) == [2] * 4 + [3] * 8 + [4] * 4


def test_exact_views_put_the_detected_corners_on_the_truth() -> None:
    spec = boards.load_board("even-larger-4x4")
    T = [_view()]
    imgs = cb.exact_views(spec, T, K, (1280, 720))
    m = cb.measure(imgs, T, K, spec, 0.0, 0.0)
    assert abs(m["inner"]) < CLEAN_EDGE_TOL_PX and abs(m["outer"]) < CLEAN_EDGE_TOL_PX
    assert m["corner_rms"] < 0.05
