"""What a ``capture --resume`` keeps of the capture it continues: the frames still on disk, taken at the poses
of the pose list it is given (a resume with another list would mix two lists in one capture)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from exocal.capture.session import MANIFEST, frame_index
from exocal.errors import InputFileError
from exocal.geometry.se3 import Array
from exocal.schema import CaptureManifest

#: A recorded frame belongs to pose i of the list when its measured joints are this close to it [rad], or twice the
#: capture's settle tolerance if more (a settled arm is within that, thousandths of a radian by default; another
#: list's pose is tenths away).
RESUME_TOL_RAD = 0.05


def resumable(
    m: CaptureManifest,
    out_dir: Path,
    poses_rad: Array | None,
    poses_where: str,
    joint_names: Sequence[str],
    warn: Callable[[str], None],
    settle_tol_rad: float = 0.0,
) -> CaptureManifest:
    """The manifest without the frames whose image is gone (their poses are captured again, said by ``warn``);
    refuses frames taken at other joints than their pose of ``poses_rad`` (m, n) [rad] (None: a manual capture)."""
    where = out_dir / MANIFEST
    tol = max(RESUME_TOL_RAD, 2.0 * settle_tol_rad)
    kept = []
    for f in m.frames:
        if (out_dir / f.image).is_file():
            kept.append(f)
        else:
            warn(f"{f.image} is listed in {where} but the file is gone: its pose is captured again")
    if poses_rad is not None:
        for f in kept:
            i = frame_index(f.image)
            if i is None or f.joint_positions is None or len(f.joint_positions) != np.shape(poses_rad)[1]:
                continue
            again = "resume with the pose list it was captured with, or capture into a new --out"
            if i >= len(poses_rad):
                raise InputFileError(where, f"{f.image} is pose {i}, but {poses_where} has {len(poses_rad)}: {again}")
            off = np.abs(np.asarray(f.joint_positions) - poses_rad[i])
            j = int(np.argmax(off))
            if off[j] > tol:
                raise InputFileError(
                    where,
                    f"{f.image} was taken {off[j]:.3f} rad ({joint_names[j]}) away from pose {i} of {poses_where} "
                    f"(more than {tol:g} rad): it comes from another pose list; {again}",
                )
    return m.model_copy(update={"frames": kept})
