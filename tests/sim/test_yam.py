"""The YAM bimanual sim end to end: `exocal bimanual --sim` on a few rendered frames vs ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from exocal.baseboard.station import load_station
from exocal.cli.app import app
from exocal.geometry import se3

STATION = Path(__file__).resolve().parents[2] / "examples" / "station_bimanual.json"
#: Measured in this scene (3 frames, photometric pooling): 0.09-0.13 mm / 0.004-0.006 deg per arm, 0.02 mm
#: between the bases (the mean image's edge-fit corners alone: 0.34-0.38 mm, biased by the 0.5 px lens blur).
ARM_POS_TOL_MM = 0.4
ARM_ROT_TOL_DEG = 0.02
BASES_POS_TOL_MM = 0.3

pytestmark = pytest.mark.slow


def test_bimanual_sim_matches_ground_truth(tmp_path: Path) -> None:
    pytest.importorskip("yam_common")
    out = tmp_path / "sim"
    r = CliRunner().invoke(
        app, ["bimanual", "--sim", "--station", str(STATION), "--out", str(out), "--sim-frames", "3", "--seed", "1"]
    )
    assert r.exit_code == 0, r.output
    assert "sim error of T_right_base_in_left_base" in r.output
    res = json.loads((out / "bimanual.json").read_text())
    for arm in ("arm1", "arm2"):
        a = res["arms"][arm]
        assert a["n_frames_detected"] == 3 and a["median_marker_px"] > 25  # 1080p, ~1.2 m: ~30 px markers
        assert a["pooling_method"] == "photometric"
        assert a["T_cam_in_base_pos_err_mm"] < ARM_POS_TOL_MM and a["T_cam_in_base_rot_err_deg"] < ARM_ROT_TOL_DEG
        # the reported 1-sigma is of the size of the actual error (not sqrt(n) over-confident)
        assert 0.25 < a["T_cam_in_base_pos_err_mm"] / a["uncertainty"]["pos_mm"] < 4.0
    assert res["T_right_base_in_left_base_pos_err_mm"] < BASES_POS_TOL_MM
    # the scene: left arm (mirrored mount) yawed 180 deg, 0.6 m from the right arm along the left base's -y
    T_rl = np.array(res["T_right_base_in_left_base"])
    truth = se3.make_T(se3.rpy_to_R([0.0, 0.0, np.pi]), [0.0, 0.6, 0.0])
    pos_mm, rot_deg = se3.pose_error(T_rl, truth)
    assert pos_mm < BASES_POS_TOL_MM and rot_deg < 2 * ARM_ROT_TOL_DEG
    rr = json.loads((out / "calibration_results.json").read_text())
    assert rr["cameras"]["scene__arm1"]["intrinsics"]["source"] == "simulation"
    assert load_station(STATION).arm("arm2").mirror_x
