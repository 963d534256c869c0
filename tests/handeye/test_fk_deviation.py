"""handeye.fk_deviation: the per-frame deviation model's Jacobian against finite differences."""

import numpy as np
import synth

from exocal.estimation.uncertainty import numeric_jacobian
from exocal.geometry import se3
from exocal.geometry.projection import intrinsics_vector
from exocal.handeye.chain import Unknowns
from exocal.handeye.closed_form import chain_motion
from exocal.handeye.fk_deviation import DeviationModel
from exocal.handeye.observations import chain_data


def test_deviation_jacobian_matches_finite_differences():
    s, obs, Th = synth.fk_noisy_scene(0, 4)
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in Th])
    init = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    pb = DeviationModel(data, init, (0, 1, 2, 3), True)
    rng = np.random.default_rng(1)
    D = se3.exp6(rng.normal(0, 1e-3, (4, 6)))
    x = pb.model(D).x0() + rng.normal(0, 1e-4, pb.model(D).n_params)
    _, Jd, _ = pb.linearise(x, D)
    for f in range(4):

        def res(d, f=f):
            Dp = D.copy()
            Dp[f] = D[f] @ se3.exp6(d[None])[0]
            return pb.model(Dp).residuals(x)

        Jn = numeric_jacobian(res, np.zeros(6), 1e-7).reshape(-1, 2, 6)
        rows = data.frame_index == f
        np.testing.assert_allclose(Jd[rows], Jn[rows], rtol=1e-5, atol=1e-4)
        assert np.abs(Jn[~rows]).max() == 0.0  # a frame's deviation touches only its own corners
