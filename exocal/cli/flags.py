"""Core messages name parameters (``use_frames``, ``fix_intrinsics`` ...); the command line prints flags.

The core never knows how it was called, so its errors, warnings and reject reasons name the
parameter; where the command layer prints one, :func:`with_flags` puts the flag in its place.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

#: Parameter name in core messages -> the command-line flag that sets it.
PARAMETER_FLAGS: Mapping[str, str] = {
    "use_frames": "--use-frames",
    "fix_intrinsics": "--fix-intrinsics",
    "robot_xml": "--robot-xml",
    "hand_body": "--hand-body",
}
_PATTERN = re.compile(r"(?<![\w-])(" + "|".join(re.escape(k) for k in PARAMETER_FLAGS) + r")(?![\w])")


def with_flags(message: str, flags: Mapping[str, str] = PARAMETER_FLAGS) -> str:
    """``message`` with each whole-word parameter name of ``flags`` replaced by its flag."""
    if flags is PARAMETER_FLAGS:
        return _PATTERN.sub(lambda m: flags[m.group(1)], message)
    for name, flag in flags.items():
        message = re.sub(rf"(?<![\w-]){re.escape(name)}(?![\w])", flag, message)
    return message
