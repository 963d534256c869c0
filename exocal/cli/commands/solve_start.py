"""The first steps of `exocal solve`, before any heavy import: load the capture and start its detection.

The detection pool's workers read and detect the frames while this process imports the solver, the
result and the pictures (:mod:`exocal.cli.commands.solve_run`); only light modules are imported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exocal.cli.commands.capture_detect import collect_capture_detection, start_capture_detection
from exocal.errors import ExocalError
from exocal.files.capture_folder import Capture, load_capture
from exocal.vision.batch import PendingDetections
from exocal.vision.detect import CORNER_REFINE, BoardObservation


@dataclass
class StartedSolve:
    """A loaded capture whose detection runs (:meth:`observations` waits for it); close it when done."""

    cap: Capture
    described: Any  # the FK model of robot.description (a DescriptionArm), or None
    pending: PendingDetections

    def observations(self) -> list[BoardObservation | None]:
        return collect_capture_detection(self.pending, len(self.cap.image_paths))

    def close(self) -> None:
        self.pending.close()

    def __enter__(self) -> StartedSolve:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def start_solve(capture_dir: Path, corner_refine: str = "edge", workers: int = 0) -> StartedSolve:
    """Load ``capture_dir`` (every check that needs no pixels) and start detecting its board."""
    from exocal.cli.commands.robot_options import manifest_robot

    if corner_refine not in CORNER_REFINE:
        raise ExocalError(f"`corner_refine` '{corner_refine}': expected one of {', '.join(CORNER_REFINE)}")
    described = manifest_robot(capture_dir)  # robot.description: FK of a URDF/MJCF robot (MuJoCo)
    cap = load_capture(capture_dir, robot=described)
    return StartedSolve(cap, described, start_capture_detection(cap, corner_refine, workers))
