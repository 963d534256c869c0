"""Both arm bases in one frame: each arm's pooled camera pose, and the right base in the left base."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from exocal.baseboard.pooled import ArmPoolResult
from exocal.baseboard.station import StationArm, T_right_base_in_left_base
from exocal.baseboard.tracker import Tracker, board_not_found
from exocal.errors import SolveError
from exocal.geometry.se3 import Array


@dataclass(frozen=True)
class BimanualPose:
    """The arms that were solved, why the others were not, and the bases' relative pose when both were."""

    results: dict[str, ArmPoolResult]  # by arm name
    missing: list[str]  # one reason per arm whose board was never seen
    T_right_base_in_left_base: Array | None  # (4, 4) [m]; None unless both arms were solved


def bimanual_pose(
    results: Mapping[str, ArmPoolResult], left: StationArm, right: StationArm, missing: list[str] | None = None
) -> BimanualPose:
    """Place the right base in the left base (the world) from each arm's pooled ``T_cam_in_base``."""
    T_rl = None
    if left.name in results and right.name in results:
        T_rl = T_right_base_in_left_base(results[left.name].T_cam_in_base, results[right.name].T_cam_in_base)
    return BimanualPose(dict(results), list(missing or []), T_rl)


def solve_bimanual(tracker: Tracker, left: StationArm, right: StationArm, top_k: int) -> BimanualPose:
    """Pooled solve of every arm whose board was seen; a :class:`SolveError` when neither was."""
    results, missing = {}, []
    for arm in (left, right):
        pooler = tracker.poolers[arm.name]
        if pooler.n_detected == 0:
            missing.append(board_not_found(arm, tracker.n_frames, pooler.n_off_layout))
        else:
            results[arm.name] = tracker.solve(arm.name, top_k)
    if not results:
        raise SolveError("; ".join(missing))
    return bimanual_pose(results, left, right, missing)
