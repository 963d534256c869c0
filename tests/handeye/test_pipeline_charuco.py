"""solve_chain on ChArUco observations (chessboard corners, 1 point per id): accuracy, the print-scale
check, a glitched corner, frames with too few corners."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import synth

from exocal.geometry import se3
from exocal.handeye.pipeline import SolveOptions, SolveOutcome, solve_chain

BOARD = "charuco-a4-6x8-25mm"
NOISE_PX = 0.15
# eye-to-hand, camera 1.2 m from the 15 x 20 cm board: same targets as the grid board's (test_pipeline)
POS_TOL_MM, ROT_TOL_DEG = 1.0, 0.15
SCALE_TOL = 0.002


@pytest.fixture(scope="module")
def scene() -> synth.Scene:
    return synth.make_scene(np.random.default_rng(0), 16, "eye_to_hand", board=BOARD)


def _solve(scene: synth.Scene, obs: list | None = None, **kw: object) -> SolveOutcome:
    obs = synth.observations(scene, np.random.default_rng(1), NOISE_PX) if obs is None else obs
    return solve_chain(obs, scene.T_hand_in_world, synth.SIZE, SolveOptions(mode=scene.mode, **kw))  # type: ignore[arg-type]


def test_recovers_camera_from_chessboard_corners(scene: synth.Scene) -> None:
    obs = synth.observations(scene, np.random.default_rng(1), NOISE_PX)
    assert obs[0] is not None and obs[0].points_per_id == 1 and obs[0].n_corners == 35
    out = _solve(scene, obs)
    pos_mm, rot_deg = se3.pose_error(out.T_cam_in_mount, scene.T_cam_in_mount)
    assert pos_mm < POS_TOL_MM and rot_deg < ROT_TOL_DEG, (pos_mm, rot_deg)
    assert abs(out.board_scale - 1.0) < SCALE_TOL and len(out.used) == 16


def test_charuco_printed_at_97_percent_says_measure_a_square(scene: synth.Scene) -> None:
    out = _solve(dataclasses.replace(scene, scale=0.97))
    assert abs(out.board_scale - 0.97) < SCALE_TOL
    w = [m for m in out.warnings if "printed at" in m]
    assert len(w) == 1 and "printed at 97.00 %" in w[0] and "measure a black square" in w[0] and "25.00 mm" in w[0]


def test_a_glitched_corner_is_dropped_and_short_frames_rejected_with_the_count(scene: synth.Scene) -> None:
    obs = synth.observations(scene, np.random.default_rng(1), NOISE_PX)
    o = obs[3]
    assert o is not None
    moved = o.image_points_px.copy()
    moved[7] += [6.0, -4.0]
    obs[3] = dataclasses.replace(o, image_points_px=moved)
    short = obs[5]
    assert short is not None
    obs[5] = short.subset(np.arange(len(short.ids)) < 5)
    out = _solve(scene, obs)
    assert out.n_markers_dropped == 1 and out.frames[3].n_corners == 34 and out.frames[3].used
    assert not out.frames[5].used and out.frames[5].reject_reason == "only 5 corners (need >= 8)"
