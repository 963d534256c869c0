"""Checks of numeric command-line options, shared by the commands (one-line ExocalError naming the flag)."""

from __future__ import annotations

import math

from exocal.errors import ExocalError


def check_number(flag: str, value: float | None, *, minimum: float = 0.0, strict: bool = True, unit: str = "") -> None:
    """``value`` (when given) is a finite number above ``minimum`` (or at least it, with ``strict=False``)."""
    if value is None:
        return
    ok = math.isfinite(value) and (value > minimum if strict else value >= minimum)
    if not ok:
        bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
        raise ExocalError(f"{flag}: expected a finite number {bound}{f' {unit}' if unit else ''}, got {value}")


def check_host(flag: str, host: str) -> None:
    """A host name or IP address, not a URL (``ws://robot:9090`` names the scheme and port too)."""
    if "://" in host or "/" in host or not host.strip():
        raise ExocalError(
            f"{flag} {host!r}: expected a host name or IP address such as robot-pc or 192.168.1.10, not a URL "
            "(the port goes in --port)"
        )


def check_port(flag: str, port: int) -> None:
    """A TCP port number, 1..65535."""
    if not 1 <= port <= 65535:
        raise ExocalError(f"{flag}: expected a TCP port number 1..65535, got {port}")
