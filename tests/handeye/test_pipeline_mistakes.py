"""Classic lab mistakes caught by the solver: camera moved mid-capture, nothing detected."""

import numpy as np
import pytest
import synth
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.geometry import se3
from exocal.handeye.mistakes import CameraMovedError
from exocal.handeye.pipeline import SolveOptions, solve_chain

POS_TOL_MM = 0.5


def _moved_scene(split: int = 10, n: int = 18):
    rng = np.random.default_rng(5)
    s = synth.make_scene(rng, n)
    bump = se3.make_T(se3.rpy_to_R([0.0, 0.03, 0.02]), [0.03, 0.0, 0.01])  # camera knocked 3 cm, ~2 deg
    T_A2 = s.T_cam_in_mount @ bump
    for k in range(split, n):
        s.T_board_in_cam[k] = se3.invert(T_A2) @ s.T_hand_in_world[k] @ s.T_board_in_mount
    return s, synth.observations(s, rng, 0.15)


def test_camera_moved_mid_capture_is_named_with_the_split():
    s, obs = _moved_scene()
    with pytest.raises(CameraMovedError, match="moved between frame 9 and frame 10") as exc:
        solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions())
    assert "`use_frames` 0-9" in str(exc.value) and "--" not in str(exc.value)
    assert exc.value.data["split_after"] == 9


@pytest.mark.slow
def test_use_frames_picks_one_group_and_solves_it():
    s, obs = _moved_scene()
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions(use_frames=list(range(10))))
    assert se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0] < POS_TOL_MM


@pytest.mark.slow
def test_a_few_bad_frames_are_not_mistaken_for_a_moved_camera():
    rng = np.random.default_rng(6)
    s = synth.make_scene(rng, 18)
    obs = synth.observations(s, rng, 0.15)
    Th = list(s.T_hand_in_world)
    Th[3], Th[11], Th[15] = Th[12], Th[2], Th[6]  # three images paired with wrong poses
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions())
    rejected = {f.index for f in out.frames if not f.used}
    assert rejected == {3, 11, 15}
    err = se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0]
    assert err < 3.0 * out.sigma_cam_in_mount.pos_mm  # within the reported uncertainty of the 15 good frames


def test_no_marker_found_lists_what_was_tried(tmp_path):
    s = synth.make_scene(np.random.default_rng(7), 4)
    synth.write_capture(tmp_path / "cap", s)
    import cv2

    for f in (tmp_path / "cap" / "frames").glob("*.png"):  # blank every frame
        cv2.imwrite(str(f), np.full((1080, 1920, 3), 128, np.uint8))
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["solve", str(tmp_path / "cap"), "--out", str(out)])
    assert r.exit_code == 1
    msg = r.output.replace("\n", " ")
    for needle in ("in all 4 frames", "DICT_6X6_250", "1920x1080", "wrong dictionary", "mirrored", "too far"):
        assert needle in msg
    assert not out.exists()


@pytest.mark.slow
def test_a_glitched_marker_is_dropped_not_the_whole_frame():
    rng = np.random.default_rng(8)
    s = synth.make_scene(rng, 15)
    obs = synth.observations(s, rng, 0.05)
    o = obs[4]
    pts = o.image_points_px.copy()
    pts[8:12] += np.array([[1.5, 0.0], [0.0, 0.0], [1.5, -1.0], [0.0, 0.8]])  # marker 3: bad edge fit
    import dataclasses

    obs[4] = dataclasses.replace(o, image_points_px=pts)
    out = solve_chain(obs, s.T_hand_in_world, synth.SIZE, SolveOptions())
    assert out.n_markers_dropped == 1
    assert out.frames[4].used and out.frames[4].n_corners == o.n_corners - 4
    assert any("dropped 1 marker whose corners disagree" in w for w in out.warnings)
    assert se3.pose_error(out.T_cam_in_mount, s.T_cam_in_mount)[0] < 3.0 * out.sigma_cam_in_mount.pos_mm
