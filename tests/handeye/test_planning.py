"""exocal.planning: predicted calibration uncertainty of a pose list (no rendering)."""

import numpy as np
import pytest
import synth

from exocal.geometry import se3
from exocal.handeye import planning


def _scene(n=20, rot=0.35, seed=3):
    return synth.make_scene(np.random.default_rng(seed), n, rot_sigma_rad=rot)


@pytest.mark.slow
def test_good_pose_list_predicts_small_sigma_matching_monte_carlo():
    s = _scene()
    p = planning.plan(
        s.T_hand_in_world, s.T_cam_in_mount, s.T_board_in_mount, s.K, synth.SIZE, s.board, corner_noise_px=0.15
    )
    assert p.visible == list(range(20)) and not p.hidden
    assert p.sigma_camera is not None and p.sigma_camera.pos_mm < 1.0
    # the prediction is the covariance the solver reports for the same noise
    from exocal.handeye.pipeline import SolveOptions, solve_chain

    out = solve_chain(
        synth.observations(s, np.random.default_rng(9), 0.15), s.T_hand_in_world, synth.SIZE, SolveOptions()
    )
    ratio = out.sigma_cam_in_mount.pos_mm / p.sigma_camera.pos_mm
    assert 0.6 < ratio < 1.6


def test_hidden_poses_are_named():
    s = _scene(6)
    flip = se3.make_T(se3.rpy_to_R([np.pi, 0, 0]), [0, 0, 0])
    away = (
        s.T_hand_in_world[0] @ s.T_board_in_mount @ flip @ se3.invert(s.T_board_in_mount)
    )  # board turned over in place
    far = s.T_hand_in_world[1].copy()
    far[:3, 3] += np.array([0.0, 3.0, 0.0])  # out of the image
    p = planning.plan([*s.T_hand_in_world, away, far], s.T_cam_in_mount, s.T_board_in_mount, s.K, synth.SIZE, s.board)
    assert set(p.hidden) == {6, 7}
    assert "edge-on or from behind" in p.hidden[6]
    assert "outside the image" in p.hidden[7]


def test_degenerate_list_names_missing_axis_and_too_few():
    s = _scene(12, rot=0.0)  # orientations only from look-at: little rotation diversity
    ok, msgs = planning.plan(
        s.T_hand_in_world, s.T_cam_in_mount, s.T_board_in_mount, s.K, synth.SIZE, s.board
    ).verdict()
    assert not ok and any("rotat" in m for m in msgs)
    ok2, msgs2 = planning.plan(
        s.T_hand_in_world[:2], s.T_cam_in_mount, s.T_board_in_mount, s.K, synth.SIZE, s.board
    ).verdict()
    assert not ok2 and "need >= 3" in msgs2[0]


def test_single_rotation_axis_is_found_with_a_stable_sign() -> None:
    from exocal.geometry import se3
    from exocal.handeye.planning import single_rotation_axis

    rng = np.random.default_rng(3)
    axis = np.array([0.3, -0.4, 0.866])
    axis /= np.linalg.norm(axis)
    base = se3.random_pose(rng)
    Ts = [se3.make_T(se3.rotvec_to_R(axis * a), rng.normal(size=3)) @ base for a in np.linspace(-0.5, 0.5, 7)]
    d = single_rotation_axis(Ts)
    assert d is not None and abs(abs(d @ axis) - 1.0) < 1e-9 and d[2] > 0
    d_rev = single_rotation_axis(Ts[::-1])
    assert d_rev is not None and np.allclose(d, d_rev, atol=1e-9)
    two_axes = [*Ts, se3.make_T(se3.rotvec_to_R([0.4, 0.0, 0.0]), np.zeros(3)) @ base]
    assert single_rotation_axis(two_axes) is None
