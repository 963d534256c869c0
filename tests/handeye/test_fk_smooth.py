"""The common-joint-offset test of the FK-error fit's deviations, and the selection's use of it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from exocal import boards
from exocal.geometry import se3
from exocal.geometry.kinematics import panda
from exocal.handeye import fk_smooth, model_report
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import pnp
from exocal.vision.detect import BoardObservation

ROOT = Path(__file__).resolve().parents[2]
N_FRAMES = 20
#: Recorded-joint errors of the two robots [rad]: i.i.d. per pose and joint / a constant offset plus a little noise.
IID_RAD, OFFSET_RAD, OFFSET_NOISE_RAD = 2e-4, 5e-4, 3e-5


def jacobians(rng: np.random.Generator, n: int = N_FRAMES) -> np.ndarray:
    return rng.normal(0.0, 0.3, (n, 6, 7))


def test_random_joint_errors_are_called_smooth_at_about_the_tests_level() -> None:
    """d_i = J_i e_i with i.i.d. e_i: the statistic is F(7, 6F - 7)-like, so over 400 seeded draws it exceeds the
    ALPHA quantile in about ALPHA of them (4.25 % measured over 2000 draws)."""
    rng = np.random.default_rng(0)
    smooth = 0
    for _ in range(400):
        J = jacobians(rng)
        t = fk_smooth.offset_test(np.einsum("fij,fj->fi", J, rng.normal(0, 1e-4, (N_FRAMES, 7))), J)
        assert t is not None and t.dof == (7, 6 * N_FRAMES - 7)
        smooth += t.smooth
    assert 0.4 * fk_smooth.ALPHA < smooth / 400 < 1.6 * fk_smooth.ALPHA


@pytest.mark.parametrize("n_joints", [5, 6])
def test_fewer_joints_count_the_deviations_their_joints_can_make(n_joints: int) -> None:
    """A 5-joint arm's J_i J_i^T has rank 5: the dofs are 5 per pose, and random errors are still called smooth
    at about the test's level (measured over 1000 draws: 6.3 % for 5 joints, 4.8 % for 6)."""
    rng = np.random.default_rng(5)
    smooth = 0
    for _ in range(400):
        J = jacobians(rng)[:, :, :n_joints]
        t = fk_smooth.offset_test(np.einsum("fij,fj->fi", J, rng.normal(0, 1e-4, (N_FRAMES, n_joints))), J)
        assert t is not None and t.dof == (n_joints, min(n_joints, 6) * N_FRAMES - n_joints)
        smooth += t.smooth
    assert 0.4 * fk_smooth.ALPHA < smooth / 400 < 1.6 * fk_smooth.ALPHA


def test_a_common_offset_is_found_and_recovered() -> None:
    rng = np.random.default_rng(1)
    J = jacobians(rng)
    dq = rng.normal(0, 5e-4, 7)
    e = rng.normal(0, 3e-5, (N_FRAMES, 7))
    t = fk_smooth.offset_test(np.einsum("fij,fj->fi", J, dq + e), J)
    assert t is not None and t.smooth and t.explained > 0.9
    assert np.allclose(t.offset_rad, dq, atol=5e-5)


def test_no_test_without_resolvable_offsets() -> None:
    assert fk_smooth.offset_test(np.ones((N_FRAMES, 6)), np.zeros((N_FRAMES, 6, 7))) is None
    assert fk_smooth.offset_test(np.zeros((N_FRAMES, 6)), jacobians(np.random.default_rng(2))) is None  # no deviation


def panda_capture(q_recorded: list[np.ndarray], q_true: np.ndarray, rng: np.random.Generator):  # type: ignore[no-untyped-def]
    """Board corners (0.03 px noise) of the simulator's scene at the true joints; hand poses from the recorded."""
    from exocal.sim.camera import DEFAULT_CAMERA
    from exocal.sim.scene import DEFAULT_BOARD, DEFAULT_T_BOARD_IN_HAND

    arm, spec = panda(), boards.load_board(DEFAULT_BOARD)
    geo = boards.geometry(spec)
    cam = DEFAULT_CAMERA
    obs: list[BoardObservation | None] = []
    for q in q_true:
        T = se3.invert(cam.T_cam_in_world) @ arm.T_hand_in_world(q) @ DEFAULT_T_BOARD_IN_HAND
        uv = pnp.project(geo.points, T, cam.K, np.zeros(5)) + rng.normal(0, 0.03, (len(geo.points), 2))
        obs.append(BoardObservation(spec, geo.point_ids, geo.points, uv))
    return obs, [arm.T_hand_in_world(q) for q in q_recorded], cam.image_size


@pytest.fixture(scope="module")
def q_true() -> np.ndarray:
    return np.asarray(json.loads((ROOT / "examples" / "panda_calib_poses.json").read_text())["poses"])[:N_FRAMES]


@pytest.mark.slow
def test_random_fk_errors_leave_the_rigid_chain_and_blends_out(q_true: np.ndarray) -> None:
    """I.i.d. joint errors: FK errors are evident but no common offset: the choice is an FK-error model, no blend,
    and the summary says why."""
    rng = np.random.default_rng(3)
    q_rec = [q + rng.normal(0, IID_RAD, 7) for q in q_true]
    obs, Th, size = panda_capture(q_rec, q_true, rng)
    out = solve_chain(obs, Th, size, SolveOptions(), joint_positions=q_rec, robot=panda())
    sel = out.selection
    assert sel is not None and sel.fk_offset_test is not None and not sel.fk_offset_test.smooth
    assert sel.rigid_left_out and sel.blend is None and sel.chosen.fk_errors
    assert any(not s.candidate.fk_errors for s in sel.scores)  # the rigid chain was scored, then left out
    line = model_report.summary(sel, out.used, out.selection_frames)
    assert "random per pose" in line
    fk_best = min(s.heldout_rms_px for s in sel.scores if s.candidate.fk_errors)
    assert sel.chosen_score.heldout_rms_px <= fk_best * 1.02  # compared with the FK-error models only
    assert ("next best" in line) == (sel.chosen_score.heldout_rms_px == fk_best)
    # --fk-errors forced: no rigid chain scored, so none is "left out"
    forced = solve_chain(obs, Th, size, SolveOptions(model_fk_errors=True), joint_positions=q_rec, robot=panda())
    assert forced.selection is not None and not forced.selection.rigid_left_out
    assert all(s.candidate.fk_errors for s in forced.selection.scores)


@pytest.mark.slow
def test_a_constant_joint_offset_keeps_every_model_in_the_choice(q_true: np.ndarray) -> None:
    rng = np.random.default_rng(4)
    offset = rng.normal(0, OFFSET_RAD, 7)
    q_rec = [q + offset + rng.normal(0, OFFSET_NOISE_RAD, 7) for q in q_true]
    obs, Th, size = panda_capture(q_rec, q_true, rng)
    out = solve_chain(obs, Th, size, SolveOptions(), joint_positions=q_rec, robot=panda())
    sel = out.selection
    assert sel is not None and sel.fk_offset_test is not None and sel.fk_offset_test.smooth
    assert not sel.rigid_left_out and "random per pose" not in model_report.summary(sel)
