"""Numeric option checks: finite, above (or at) the minimum, one line naming the flag."""

import pytest

from exocal.cli.options import check_number
from exocal.errors import ExocalError


def test_accepts_valid_and_absent_values() -> None:
    check_number("--x", None)
    check_number("--x", 0.5)
    check_number("--x", 0.0, strict=False)


@pytest.mark.parametrize(
    ("value", "strict", "expect"),
    [(float("nan"), True, "--x: expected a finite number > 0 mm, got nan"),
     (float("inf"), False, "--x: expected a finite number >= 0 mm, got inf"),
     (0.0, True, "got 0.0"),
     (-1.0, False, "got -1.0")],
)  # fmt: skip
def test_refuses_non_finite_and_out_of_range(value: float, strict: bool, expect: str) -> None:
    with pytest.raises(ExocalError, match=expect.replace("(", r"\(")):
        check_number("--x", value, strict=strict, unit="mm")
