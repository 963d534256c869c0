"""The answer on screen: a pose as xyz [m], quaternion xyzw and rpy [deg], with its frames named."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from rich.markup import escape

from exocal.cli.ui import console
from exocal.files.result_frames import FrameTransform, xyz_quat_rpy


def pose_lines(t: FrameTransform) -> list[str]:
    """Three lines: which pose, then its numbers."""
    xyz, q, rpy = xyz_quat_rpy(t.T_child_in_parent)
    deg = np.degrees(rpy)
    return [
        f"{t.child} in {t.parent} (T_child_in_parent):",
        "  xyz [m]        " + " ".join(f"{v:+.5f}" for v in xyz),
        "  quat xyzw      " + " ".join(f"{v:+.6f}" for v in q),
        "  rpy [deg]      " + " ".join(f"{v:+.3f}" for v in deg) + "  (fixed-axis roll x, pitch y, yaw z)",
    ]


def intrinsics_line(K: Sequence[Sequence[float]], dist: Sequence[float], source: str) -> str:
    """The intrinsics a camera pose holds with (a solve refines them): what the camera driver must use."""
    k = np.asarray(K, dtype=np.float64)
    d = " ".join(f"{v:+.4g}" for v in dist) if any(dist) else "none"
    return (
        f"with the intrinsics of {source}: fx {k[0, 0]:.2f} fy {k[1, 1]:.2f} cx {k[0, 2]:.2f} cy {k[1, 2]:.2f} px, "
        f"dist {d} (the pose holds with these: give the camera driver them, e.g. its camera_info)"
    )


def print_transforms(
    transforms: Sequence[FrameTransform],
    written: Sequence[Path],
    notes: Mapping[Path, str] | None = None,
    intrinsics: str | None = None,
) -> None:
    """The poses (then ``intrinsics``, :func:`intrinsics_line`), then every file written (with its note after ': ',
    e.g. a picture's verdict)."""
    for t in transforms:
        for line in pose_lines(t):
            console.print(escape(line), highlight=False, soft_wrap=True)
    if intrinsics:
        console.print(escape(intrinsics), highlight=False, soft_wrap=True)
    if written:
        console.print("wrote:", highlight=False)
        for p in written:
            note = (notes or {}).get(p)
            console.print(
                f"  {escape(str(p))}" + (f": {escape(note)}" if note else ""), highlight=False, soft_wrap=True
            )
