"""handeye.model_fit: one candidate's fit takes the joints only with the joint-space FK prior; a blend refits each
of its two fits as the model it was."""

import numpy as np
import pytest
import synth

from exocal.errors import SolveError
from exocal.geometry.kinematics import panda
from exocal.geometry.projection import intrinsics_vector
from exocal.handeye import model_fit
from exocal.handeye.chain import Unknowns
from exocal.handeye.closed_form import chain_motion
from exocal.handeye.fk_errors import motion_jacobians
from exocal.handeye.model_candidates import Candidate, fk_variants
from exocal.handeye.observations import chain_data


@pytest.fixture(scope="module")
def fk_data():
    s, obs, Th = synth.fk_noisy_scene(5, 16)
    q = list(np.random.default_rng(6).uniform(-1.0, 1.0, (16, 7)))
    data = chain_data(obs, [chain_motion(T, "eye_to_hand") for T in Th])
    jac = motion_jacobians(panda(), q, "eye_to_hand")
    u0 = Unknowns(s.T_cam_in_mount, s.T_board_in_mount, intrinsics_vector(s.K, np.zeros(5)), 1.0)
    return data, jac, u0


def test_each_prior_fits_as_named_whatever_the_caller_passes(fk_data):
    data, jac, u0 = fk_data
    joint, pose = fk_variants(Candidate(False, "k1k2", False), (True, False))
    assert joint.joint_prior and not pose.joint_prior and joint.label.startswith("per-pose FK errors in joint space")
    f_joint = model_fit.fit(data, u0, joint, jac)
    f_pose = model_fit.fit(data, u0, pose, jac)  # the Jacobians passed, not used: the per-axis prior
    assert f_joint.fk is not None and f_joint.fk.sigma_fk_joint_rad is not None
    assert f_pose.fk is not None and f_pose.fk.sigma_fk_joint_rad is None
    assert f_joint.fk.corrected_rms_px != f_pose.fk.corrected_rms_px  # two different fits
    assert f_joint.candidate == joint and f_pose.candidate == pose
    with pytest.raises(SolveError, match="motion Jacobians"):
        model_fit.fit(data, u0, joint, None)
    with pytest.raises(ValueError, match="FK-error model only"):
        Candidate(False, "k1k2", False, joint_prior=True)


@pytest.mark.parametrize("prior", ["joints", "hand_pose"])
def test_a_blend_refits_its_fk_half_with_its_own_prior(fk_data, prior):
    data, jac, u0 = fk_data
    joint, pose = fk_variants(Candidate(False, "k1k2", False), (True, False))
    fc = joint if prior == "joints" else pose
    rigid = model_fit.fit(data, u0, Candidate(False, "k1k2", False))
    blend = model_fit.blended(data, rigid, model_fit.fit(data, u0, fc, jac), 0.5)
    keep = np.arange(1, data.n_frames)  # the outlier check dropped frame 0
    again = model_fit.refit(data.subset(keep), blend, Candidate(False, "k1k2", False), jac[keep])
    assert again.blend_of is not None
    r2, f2, w = again.blend_of
    assert w == 0.5 and r2.candidate == Candidate(False, "k1k2", False) and f2.candidate == fc
    assert f2.fk is not None and (f2.fk.sigma_fk_joint_rad is not None) == (prior == "joints")


def test_a_forced_prior_is_the_only_one_scored_and_joints_need_joints():
    from exocal.errors import SolveError as Err
    from exocal.handeye.model_candidates import fk_priors

    assert fk_priors(None, True) == (True, False) and fk_priors(None, False) == (False,)
    assert fk_priors("hand_pose", True) == (False,) and fk_priors("joints", True) == (True,)
    with pytest.raises(Err, match="needs every used frame's joint_positions"):
        fk_priors("joints", False)
    with pytest.raises(Err, match="expected one of joints, hand_pose"):
        fk_priors("elastic", True)


@pytest.mark.parametrize("fk_errors", [False, True])
def test_the_second_prior_is_scored_only_where_the_robot_shows_fk_errors(fk_errors):
    """An accurate robot: the per-axis FK candidate would fit noise, so only the joint-space one is scored."""
    from exocal.handeye.pipeline import SolveOptions, solve_chain

    if fk_errors:
        s, obs, Th = synth.fk_noisy_scene(5, 16)
    else:
        rng = np.random.default_rng(31)
        s = synth.make_scene(rng, 16)
        obs, Th = synth.observations(s, rng, 0.15), s.T_hand_in_world
    q = list(np.random.default_rng(6).uniform(-1.0, 1.0, (16, 7)))
    out = solve_chain(obs, Th, synth.SIZE, SolveOptions(K_hint=s.K), joint_positions=q, robot=panda())
    assert out.selection is not None
    priors = sorted(x.candidate.joint_prior for x in out.selection.scores if x.candidate.fk_errors)
    assert priors == ([False, True] if fk_errors else [True])
