"""bench_blend: the benchmark's fits blended at a fixed FK weight (the ends are the two fits themselves)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import bench_blend  # noqa: E402
from bench import realdata as rd  # noqa: E402
from exocal.geometry import se3  # noqa: E402


def _fit(rng: np.random.Generator, fx: float, marker_scale: float | None) -> rd.Fit:
    K = np.array([[fx, 0.0, 800.0], [0.0, fx + 1.0, 600.0], [0.0, 0.0, 1.0]])
    dist = np.array([-0.1, 0.05, 0.001, -0.001, 0.01])
    return rd.Fit(se3.random_pose(rng), se3.random_pose(rng), K, dist, 1.004, None, None, marker_scale)


def test_blend_ends_are_the_fits_and_the_middle_is_between() -> None:
    rng = np.random.default_rng(4)
    a, b = _fit(rng, 1350.0, None), _fit(rng, 1360.0, 0.98)
    for w, want in ((0.0, a), (1.0, b)):
        f = bench_blend.blend(a, b, w)
        np.testing.assert_allclose(f.T_A, want.T_A, atol=1e-12)
        np.testing.assert_allclose(f.T_C, want.T_C, atol=1e-12)
        np.testing.assert_allclose(f.K, want.K, atol=1e-9)
    mid = bench_blend.blend(a, b, 0.5)
    assert mid.K[0, 0] == pytest.approx(1355.0) and mid.marker_scale == pytest.approx(0.99)  # a's is the spec: 1
    assert bench_blend.blend(a, a, 0.5).marker_scale is None  # neither measured one
