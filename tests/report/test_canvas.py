"""canvas: a filled canvas has np.full's bytes."""

from __future__ import annotations

import numpy as np
import pytest

from exocal.report.canvas import filled
from exocal.report.summary import BG
from exocal.report.verdict import COLORS_BGR


@pytest.mark.parametrize("color", [BG, *COLORS_BGR.values(), (0, 0, 0), (1, 2, 3)])
@pytest.mark.parametrize("shape", [(520, 800), (156, 1600), (1, 1), (3, 7), (0, 5)])
def test_filled_is_np_full(color: tuple[int, int, int], shape: tuple[int, int]) -> None:
    out = filled(*shape, color)
    ref = np.full((*shape, 3), color, dtype=np.uint8)
    assert out.dtype == ref.dtype and out.flags.c_contiguous and out.flags.writeable
    np.testing.assert_array_equal(out, ref)
