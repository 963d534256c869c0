"""SolveOptions / SolveOutcome: the residuals a solve reports and the frames its poses are fixed to."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import synth

from exocal.handeye.outcome import SolveOptions, SolveOutcome
from exocal.handeye.pipeline import solve_chain

NOISE_PX = 0.15


@pytest.fixture(scope="module", params=["eye_to_hand", "eye_in_hand"])
def outcome(request: pytest.FixtureRequest) -> SolveOutcome:
    rng = np.random.default_rng(5)
    s = synth.make_scene(rng, 10, request.param)
    obs = synth.observations(s, rng, NOISE_PX)
    options = SolveOptions(mode=request.param, model_fk_errors=False)
    return solve_chain(obs, list(s.T_hand_in_world), synth.SIZE, options)


def test_rigid_outcome_reports_the_chain_residual_as_its_own(outcome: SolveOutcome) -> None:
    assert outcome.fk_corrected_rms_px is None
    assert outcome.rms_px == outcome.chain_rms_px == outcome.refined.rms_px
    assert 0.5 * NOISE_PX < outcome.rms_px < 2.0 * NOISE_PX  # the corner noise, not a model error
    assert outcome.converged and outcome.iterations >= 1
    assert outcome.final_cost_per_obs <= outcome.initial_cost_per_obs


def test_fk_model_reports_its_corrected_residual_and_keeps_the_chains(outcome: SolveOutcome) -> None:
    fk = dataclasses.replace(outcome, fk_corrected_rms_px=0.5 * outcome.chain_rms_px)
    assert fk.rms_px == 0.5 * outcome.chain_rms_px and fk.chain_rms_px == outcome.chain_rms_px


def test_mounts_follow_the_mode(outcome: SolveOutcome) -> None:
    assert outcome.mounts == (("world", "hand") if outcome.mode == "eye_to_hand" else ("hand", "world"))


def test_options_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        SolveOptions().force = True  # type: ignore[misc]
