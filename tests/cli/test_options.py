"""Numeric option checks: finite, above (or at) the minimum, one line naming the flag."""

import pytest

from exocal.cli.options import check_number
from exocal.errors import ExocalError


@pytest.mark.parametrize(("value", "strict"), [(None, True), (0.5, True), (0.0, False)])
def test_accepts_valid_and_absent_values(value: float | None, strict: bool) -> None:
    try:
        check_number("--x", value, strict=strict)
    except ExocalError as exc:
        pytest.fail(f"{value} (strict={strict}) refused: {exc}")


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


@pytest.mark.parametrize("host", ["ws://127.0.0.1:9090", "robot/ws", " "])
def test_a_host_given_as_a_url_is_refused_naming_the_port_flag(host: str) -> None:
    from exocal.cli.options import check_host

    with pytest.raises(
        ExocalError, match=r"--host .*: expected a host name or IP address .* not a URL \(the port goes in --port\)"
    ):
        check_host("--host", host)
    check_host("--host", "192.168.1.10")  # a plain address passes
