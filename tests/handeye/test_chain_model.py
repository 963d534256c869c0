"""chain_model: the fast Jacobian equals the textbook per-corner product and finite differences; its parts
(cross_rows, the linearisation's terms) are what they say. refine's own tests are in test_chain.py."""

from __future__ import annotations

import numpy as np
import pytest
import synth

from exocal.estimation.uncertainty import numeric_jacobian
from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector, project_camera_points
from exocal.handeye import closed_form as handeye
from exocal.handeye.chain_model import ChainData, ChainModel, Unknowns, cross_rows
from exocal.handeye.observations import chain_data

MODES = ("eye_to_hand", "eye_in_hand")
DIST = np.array([-0.08, 0.05, 0.0008, -0.0005, -0.01])
SAME_TOL = 1e-12  # the fast and the textbook Jacobian: float rounding only, relative to each column's largest entry
FD_EPS = 1e-7  # parameter units (rad, m, px, 1)
FD_TOL = 2e-5  # |J - J_fd| relative to each column's largest entry
FD_ABS_TOL = 2e-4  # px per unit: rounding of ~1e3 px residuals over a 2e-7 step
#: free parameter choices: rigid with K fixed, K and distortion free with the scale, fx..cy only
FREE = [((), False), (tuple(range(9)), True), ((0, 1, 2, 3), False)]


def _textbook_jacobian(m: ChainModel, x: np.ndarray) -> np.ndarray:
    """(2N, P) the chain's Jacobian as first written: per-corner (N, 3, P) dP/dx times d(uv)/dP."""
    u = m.unknowns(x)
    Xs, RB, P = m.points(u)
    proj = project_camera_points(P, u.intrinsics)
    n = len(P)
    RA = u.T_cam_in_mount[:3, :3]
    M = np.einsum("ji,njk->nik", RA, RB)
    dP = np.zeros((n, 3, m.n_params))
    dP[:, :, 0:3] = se3.hat(P) @ se3.so3_right_jacobian(x[0:3])
    dP[:, :, 3:6] = -se3.rotvec_to_R(x[0:3]).T
    MC = M @ u.T_board_in_mount[:3, :3]
    dP[:, :, 6:9] = -(MC @ se3.hat(Xs)) @ se3.so3_right_jacobian(x[6:9])
    dP[:, :, 9:12] = M @ m.init.T_board_in_mount[:3, :3]
    J = proj.d_uv_d_P @ dP
    k = 12 + len(m.free_intrinsics)
    J[:, :, 12:k] = proj.d_uv_d_intr[:, :, list(m.free_intrinsics)]
    if m.free_scale:
        J[:, :, k] = np.einsum("nij,nj->ni", proj.d_uv_d_P, np.einsum("nij,nj->ni", MC, Xs / u.board_scale))
    return J.reshape(2 * n, m.n_params)


@pytest.fixture(scope="module", params=MODES)
def case(request: pytest.FixtureRequest) -> tuple[ChainData, Unknowns]:
    scene = synth.make_scene(np.random.default_rng(21), 5, request.param, scale=0.99, dist=DIST)
    obs = synth.observations(scene, np.random.default_rng(22), 0.2)
    data = chain_data(obs, [handeye.chain_motion(T, scene.mode) for T in scene.T_hand_in_world])  # type: ignore[arg-type]
    return data, Unknowns(scene.T_cam_in_mount, scene.T_board_in_mount, intrinsics_vector(scene.K, DIST), 1.0)


def _perturbed(m: ChainModel, rng: np.random.Generator) -> np.ndarray:
    x = m.x0()
    x[:12] += rng.normal(0, 0.01, 12)
    k = 12 + len(m.free_intrinsics)
    x[12:k] *= 1.0 + rng.normal(0, 1e-3, k - 12)
    if m.free_scale:
        x[k] = 0.99
    return x


@pytest.mark.parametrize(("free_intrinsics", "free_scale"), FREE)
def test_the_jacobian_equals_the_textbook_product_and_finite_differences(
    case: tuple[ChainData, Unknowns], free_intrinsics: tuple[int, ...], free_scale: bool
) -> None:
    data, init = case
    m = ChainModel(data, init, free_intrinsics, free_scale)
    x = _perturbed(m, np.random.default_rng(len(free_intrinsics)))
    J = m.jacobian(x)
    J_ref = _textbook_jacobian(m, x)
    J_fd = numeric_jacobian(m.residuals, x, FD_EPS)
    assert J.shape == J_ref.shape == (2 * len(data.image_points_px), m.n_params)
    for k, name in enumerate(m.param_names):
        scale = np.abs(J_ref[:, k]).max()
        assert np.abs(J[:, k] - J_ref[:, k]).max() <= SAME_TOL * scale, f"d/d {name}: fast != textbook"
        err = np.abs(J[:, k] - J_fd[:, k]).max()
        assert err < FD_TOL * np.abs(J_fd[:, k]).max() + FD_ABS_TOL, f"d/d {name}: |J - J_fd| = {err:.3g}"


def test_the_linearisation_carries_its_terms(case: tuple[ChainData, Unknowns]) -> None:
    data, init = case
    m = ChainModel(data, init, tuple(range(9)), True)
    x = _perturbed(m, np.random.default_rng(5))
    lin = m.linearisation(x)
    u = m.unknowns(x)
    Xs, RB, P = m.points(u)
    np.testing.assert_array_equal(lin.J, m.jacobian(x))
    np.testing.assert_array_equal(lin.P_cam_m, P)
    np.testing.assert_allclose(lin.X_fixed_m, Xs @ u.T_board_in_mount[:3, :3].T + u.T_board_in_mount[:3, 3])
    M = np.einsum("ji,njk->nik", u.T_cam_in_mount[:3, :3], RB)  # dP / dX_fixed
    D = project_camera_points(P, u.intrinsics).d_uv_d_P
    np.testing.assert_allclose(lin.d_uv_d_X_fixed, D @ M, rtol=1e-12, atol=1e-9)


def test_cross_rows_is_a_times_hat_p() -> None:
    rng = np.random.default_rng(3)
    a, p = rng.normal(size=(7, 2, 3)), rng.normal(size=(7, 3))
    np.testing.assert_allclose(cross_rows(a, p), a @ se3.hat(p), rtol=0, atol=1e-14)
    np.testing.assert_allclose(cross_rows(a, p), np.cross(a, p[:, None, :]), rtol=0, atol=1e-14)


def test_residuals_are_pixels_minus_observations(case: tuple[ChainData, Unknowns]) -> None:
    data, init = case
    m = ChainModel(data, init, (), False)
    _, _, P = m.points(init)
    uv = project_camera_points(P, init.intrinsics).uv_px
    np.testing.assert_array_equal(m.residuals(m.x0()), (uv - data.image_points_px).reshape(-1))
