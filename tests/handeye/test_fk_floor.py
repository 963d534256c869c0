"""handeye.fk_floor: the static corner floor of the FK-error model (synthetic scenes, known truth)."""

import numpy as np
import synth

from exocal.geometry.projection import intrinsics_vector
from exocal.handeye.chain import ChainModel, Unknowns, refine, static_floor
from exocal.handeye.closed_form import chain_motion
from exocal.handeye.fk_deviation import DeviationModel
from exocal.handeye.fk_errors import refine_with_fk_errors
from exocal.handeye.fk_floor import fk_static_floor
from exocal.handeye.observations import chain_data

FREE_K = (0, 1, 2, 3, 4, 5)  # fx, fy, cx, cy, k1, k2


def _truth(s: synth.Scene) -> Unknowns:
    return Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, s.dist), s.scale)


def test_with_the_deviations_pinned_it_is_the_rigid_chains_floor() -> None:
    """A prior so tight that no frame deviates: the FK-error floor is the rigid chain's (same patterns, sizes
    and propagation), for the print scale fixed (both patterns) and free (the marker pattern only)."""
    s, obs, Th = synth.fk_noisy_scene(2, 10)
    data = chain_data(obs, [chain_motion(T, s.mode) for T in Th])
    for free_scale in (False, True):
        u = refine(data, _truth(s), FREE_K, free_scale).unknowns
        rigid = ChainModel(data, u, FREE_K, free_scale)
        x = rigid.x0()
        J = rigid.jacobian(x)
        expected = static_floor(rigid, x, np.linalg.inv(J.T @ J))
        pb = DeviationModel(data, u, FREE_K, free_scale)
        pinned = np.tile(1e16 * np.eye(6), (data.n_frames, 1, 1))
        got = fk_static_floor(pb, x, np.tile(np.eye(4), (data.n_frames, 1, 1)), pinned)
        assert np.abs(expected[3:6, 3:6]).max() > 0
        np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-6 * np.abs(expected).max())


def test_fk_error_sigma_covers_the_camera_error_without_swamping_it() -> None:
    """Robot FK errors (0.5 mm / 0.03 deg per pose), K refined, print scale fixed, over 12 seeded scenes: the
    RMS camera position error is 0.5-1.5x the RMS reported 1-sigma on every axis. Sizing the floor from the
    rigid-chain residuals (which carry the FK deviations) reported 20-30x the error (ratio 0.03-0.05)."""
    errs, sigmas = [], []
    for seed in range(12):
        s, obs, Th = synth.fk_noisy_scene(seed, 20)
        data = chain_data(obs, [chain_motion(T, s.mode) for T in Th])
        u = refine(data, _truth(s), FREE_K, False).unknowns
        fit = refine_with_fk_errors(data, u, FREE_K, False).refined
        R = fit.unknowns.T_cam_in_mount[:3, :3]
        errs.append((fit.unknowns.T_cam_in_mount[:3, 3] - s.T_cam_in_mount[:3, 3]) * 1000)
        sigmas.append(np.sqrt(np.diag(R @ fit.cov_params[3:6, 3:6] @ R.T)) * 1000)
        assert fit.cov_params_static is not None
    ratio = np.sqrt(np.mean(np.square(errs), axis=0) / np.mean(np.square(sigmas), axis=0))
    assert np.all((ratio > 0.5) & (ratio < 1.5)), ratio
