"""End to end on real data: `exocal import industrial-calibration` + `exocal solve` (default options)
on industrial_calibration's ABB ChArUco capture, scored in-sample and on held-out frames.

Skipped only where ``<repo>/../shared/realdata`` is absent. The held-out score is the benchmark's
4-fold cross-validation (bench/realdata.py, the numbers in docs/benchmarks.md).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from exocal.cli.app import app

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark's cross-validation lives in bench/

from bench.realdata import ABB, cross_validate, exocal_fitter, load_detections  # noqa: E402

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(
        not ABB.is_dir(), reason=f"real data absent: {ABB} not found (../shared/realdata beside the repository)"
    ),
]

#: industrial_calibration's own test bars for this data (examples/extrinsic_hand_eye.cpp, ChArUcoGridTarget):
#: its residual figure sqrt(ceres cost / residual count) is half exocal's corner RMS (ceres' cost is half the
#: sum of squares and counts x and y apart), and the mean PnP-vs-chain difference of the board pose.
IC_RESIDUAL_FIGURE = 1.5
IC_PNP_POS_MM = 6.0
IC_PNP_ROT_DEG = 1.5
#: Bars backed by the measurements in docs/benchmarks.md ("In-sample residual of the fitted model, stable
#: outliers", branch h-accuracy), default solve on exocal's ChArUco corners, 2026-12-16: the chosen model is
#: per-pose FK errors with K refined; its own residual (rms_reprojection_px) 0.51 px, the rigid chain's
#: prediction with the same solution (rms_chain_px) 1.14 px over all 16 frames; 4-fold held-out RMS 1.45 px,
#: held-out board centre vs PnP 1.30 mm. The in-sample and held-out bars are issue 13's targets.
SOLVE_RMS_PX = 1.0
CHAIN_RMS_PX = 1.3
HELDOUT_RMS_PX = 1.5
HELDOUT_CENTRE_MM = 3.0

runner = CliRunner()


@pytest.fixture(scope="module")
def capture(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("abb") / "capture"
    res = runner.invoke(app, ["import", "industrial-calibration", str(ABB), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_import_reads_the_abb_data(capture: Path) -> None:
    m = json.loads((capture / "capture.json").read_text())
    assert m["mode"] == "eye_to_hand" and len(m["frames"]) == 16
    assert m["camera"]["image_size"] == [1600, 1200] and m["camera"]["dist"] is None
    assert m["camera"]["K"][0][0] == pytest.approx(1352.02747)
    b = m["board"]
    assert (b["kind"], b["dictionary"], b["squares_x"], b["squares_y"]) == ("charuco", "DICT_6X6_250", 5, 7)
    assert [f["source_image"].rsplit("/", 1)[-1] for f in m["frames"]] == [f"{i}.png" for i in range(16)]


def test_default_solve_meets_industrial_calibrations_bars(capture: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["solve", str(capture), "--out", str(tmp_path / "solve")])
    cal = json.loads((tmp_path / "solve" / "calibration.json").read_text())
    assert cal["rms_reprojection_px"] < SOLVE_RMS_PX, res.output
    # the rigid-chain figure stays stated beside it, and it is what industrial_calibration's bar measures
    assert cal["rms_reprojection_px"] <= cal["rms_chain_px"] < CHAIN_RMS_PX
    assert cal["rms_chain_px"] / 2.0 < IC_RESIDUAL_FIGURE
    assert cal["n_poses_used"] >= 12
    chosen = [c for c in cal["model_selection"]["candidates"] if c["chosen"]]
    assert len(chosen) == 1 and chosen[0]["in_sample_rms_px"] < chosen[0]["in_sample_chain_rms_px"]
    used = [f for f in cal["frames"] if f["used"]]
    assert all(f["rms_px"] <= f["chain_rms_px"] + 1e-9 for f in used)


def test_default_solve_predicts_held_out_frames(capture: Path) -> None:
    m = cross_validate(load_detections(capture, "exocal"), exocal_fitter(), "exocal default")
    assert m.n_frames == 16
    assert m.in_sample_model_rms_px is not None and m.in_sample_model_rms_px < SOLVE_RMS_PX
    assert m.in_sample_used_rms_px < CHAIN_RMS_PX and m.ic_rms_px < IC_RESIDUAL_FIGURE
    assert m.in_sample_pnp_pos_mm < IC_PNP_POS_MM and m.in_sample_pnp_rot_deg < IC_PNP_ROT_DEG
    assert m.heldout_rms_px < HELDOUT_RMS_PX
    assert m.heldout_centre_mm < HELDOUT_CENTRE_MM
