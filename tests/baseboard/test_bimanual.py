"""Both bases in one frame from a tracker: the relative pose, a missing arm, neither arm."""

from __future__ import annotations

import numpy as np
import pytest
from board_images import synthetic_image
from station_scenes import POS_TOL_MM, ROT_TOL_DEG, STATION, station_tracker, truth_cam_in_base, views

from exocal.baseboard.bimanual import bimanual_pose, solve_bimanual
from exocal.baseboard.station import load_station
from exocal.baseboard.tracker import PoolOptions, Tracker
from exocal.errors import SolveError
from exocal.geometry import se3


def fed_tracker(shown: list, n: int = 3) -> Tracker:
    tr = station_tracker(options=PoolOptions(pooling="corner_union"))
    rng = np.random.default_rng(0)
    for i in range(n):
        tr.add(f"f{i}", synthetic_image(shown, rng))
    return tr


def test_right_base_in_left_base_matches_the_truth() -> None:
    left, right = load_station(STATION).left_right()
    tr = fed_tracker(views())
    pose = solve_bimanual(tr, left, right, 3)
    assert set(pose.results) == {"arm1", "arm2"} and pose.missing == []
    truth = truth_cam_in_base(left.name) @ se3.invert(truth_cam_in_base(right.name))
    assert pose.T_right_base_in_left_base is not None
    pos, rot = se3.pose_error(pose.T_right_base_in_left_base, truth)
    assert pos < 2 * POS_TOL_MM and rot < 2 * ROT_TOL_DEG


def test_one_unseen_arm_is_reported_and_no_relative_pose_is_made() -> None:
    left, right = load_station(STATION).left_right()
    tr = fed_tracker(views(("arm1",)), n=2)
    pose = solve_bimanual(tr, left, right, 3)
    assert set(pose.results) == {"arm1"} and pose.T_right_base_in_left_base is None
    assert len(pose.missing) == 1 and "arm 'arm2'" in pose.missing[0] and "2 frames read" in pose.missing[0]
    assert bimanual_pose(pose.results, left, right).T_right_base_in_left_base is None


def test_neither_arm_seen_is_a_solve_error_naming_both() -> None:
    left, right = load_station(STATION).left_right()
    tr = fed_tracker([], n=1)
    with pytest.raises(SolveError, match=r"arm 'arm2'.*; .*arm 'arm1'"):
        solve_bimanual(tr, left, right, 3)
