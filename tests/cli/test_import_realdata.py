"""End to end on real data: `exocal import industrial-calibration` + `exocal solve` (default options)
on industrial_calibration's ABB ChArUco capture, scored in-sample and on held-out frames.

Skipped only where ``<repo>/../shared/realdata`` is absent. The held-out score is the benchmark's
4-fold cross-validation (bench/realdata.py, the numbers in docs/benchmarks.md).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.handeye import result as calibration
from exocal.handeye import verify
from exocal.handeye.pipeline import SolveOptions, solve_chain

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark's cross-validation lives in bench/

from bench.realdata import ABB, Detections, cross_validate, exocal_fitter, folds, load_detections  # noqa: E402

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
#: held-out board centre vs PnP 1.30 mm. Since stop 15 the default blends the rigid and FK-error fits:
#: 0.64 px, 0.97 px, held-out 1.38 px, 1.27 mm. The in-sample and held-out bars are issue 13's targets.
SOLVE_RMS_PX = 1.0
CHAIN_RMS_PX = 1.3
HELDOUT_RMS_PX = 1.5
HELDOUT_CENTRE_MM = 3.0
MOVED_M = np.array([1.0, -1.0, 0.5]) / np.linalg.norm([1.0, -1.0, 0.5]) * 0.005  # issue 14's "camera moved 5 mm"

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


def test_default_solve_blends_the_rigid_and_fk_error_fits(capture: Path, tmp_path: Path) -> None:
    """On this capture the blend predicts held-out frames better than every single model, and says so
    (docs/benchmarks.md, stop 15: all 16 frames, 4-fold: 1.32 px at FK weight 0.5 vs 1.39 px)."""
    res = runner.invoke(app, ["solve", str(capture), "--out", str(tmp_path / "solve")])
    assert res.exit_code == 0, res.output
    sel = json.loads((tmp_path / "solve" / "calibration.json").read_text())["model_selection"]
    b = sel["blend"]
    assert b is not None and 0.0 < b["fk_errors_weight"] < 1.0, sel
    assert b["weights_tried"] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert b["heldout_rms_px"] == min(b["heldout_rms_px_tried"])
    singles = [c["heldout_rms_px"] for c in sel["candidates"] if c["heldout_rms_px"] is not None]
    assert b["heldout_rms_px"] < min(singles)
    ends = {
        c["robot"]: c["heldout_rms_px"]
        for c in sel["candidates"]
        if c["intrinsics"] == b["intrinsics"] and c["board_scale"] == b["board_scale"]
    }
    assert b["heldout_rms_px_tried"][0] == ends["rigid"] and b["heldout_rms_px_tried"][-1] == ends["fk_errors"]
    assert f"blended at FK weight {b['fk_errors_weight']:.2f}" in sel["summary"]
    assert f"held-out {b['heldout_rms_px']:.2f} px" in sel["summary"]


@pytest.fixture(scope="module")
def detections(capture: Path) -> Detections:
    return load_detections(capture, "exocal")


def test_default_solve_predicts_held_out_frames(detections: Detections) -> None:
    m = cross_validate(detections, exocal_fitter(), "exocal default")
    assert m.n_frames == 16
    assert m.in_sample_model_rms_px is not None and m.in_sample_model_rms_px < SOLVE_RMS_PX
    assert m.in_sample_used_rms_px < CHAIN_RMS_PX and m.ic_rms_px < IC_RESIDUAL_FIGURE
    assert m.in_sample_pnp_pos_mm < IC_PNP_POS_MM and m.in_sample_pnp_rot_deg < IC_PNP_ROT_DEG
    assert m.heldout_rms_px < HELDOUT_RMS_PX
    assert m.heldout_centre_mm < HELDOUT_CENTRE_MM


def test_verify_passes_a_default_calibration_on_its_own_held_out_frames(detections: Detections) -> None:
    """Issue 14: `verify` at the calibration's own gate passes every real held-out frame (the benchmark's 4 folds:
    fit on 12 frames, verify the other 4), so the gate can tell a good real calibration from a moved camera;
    and the outlier verdicts of those fits agree across the folds."""
    det = detections
    names = [f"frames/{i:03d}.png" for i in range(det.n)]
    passed: list[int] = []
    undetected = 0  # held-out frames predicted worse than the move itself (exempt from failing moved)
    verdicts: dict[int, set[bool]] = {i: set() for i in det.detected}  # frame -> kept? in each fold that fits it
    for fold in folds(det.detected):
        train = [i for i in det.detected if i not in fold]
        opts = SolveOptions(mode=det.mode, K_hint=det.K_given, dist_hint=det.dist_given, use_frames=train)
        out = solve_chain(det.obs, det.T_hand_in_world, det.image_size, opts)
        for i in train:
            verdicts[i].add(i in out.used)
        board = next(o for o in det.obs if o is not None).board
        cal = calibration.build_result(out, board, names, det.image_size, None)
        assert cal.verify_thresholds is not None and cal.verify_thresholds.basis.startswith("from the calibration")
        v = verify.verify_frames(
            cal, [names[i] for i in fold], [det.obs[i] for i in fold], [det.T_hand_in_world[i] for i in fold]
        ).result
        assert v.threshold_basis == cal.verify_thresholds.basis
        assert v.passed, [(f.image, f.rms_px, f.err_mm, f.reason) for f in v.frames]
        passed += fold
        T_moved = np.asarray(cal.T_cam_world).copy()
        T_moved[:3, 3] += MOVED_M  # the camera bumped 5 mm: the same gate fails the verification, and every
        # held-out frame whose own 3D prediction error is below the move (frame 15, the one far pose, is predicted
        # 7.8 mm off unmoved: a 5 mm move cannot be told from that; before the blend it failed by 0.03 px)
        moved = cal.model_copy(update={"T_cam_world": T_moved.tolist()})
        held = ([names[i] for i in fold], [det.obs[i] for i in fold], [det.T_hand_in_world[i] for i in fold])
        vm = verify.verify_frames(moved, *held).result
        assert not vm.passed
        detectable = [
            m for f, m in zip(v.frames, vm.frames, strict=True) if f.err_mm < 1000.0 * np.linalg.norm(MOVED_M)
        ]
        assert len(detectable) >= len(fold) - 1 and all(not m.passed for m in detectable), vm.frames
        undetected += len(fold) - len(detectable)
    assert sorted(passed) == det.detected and len(passed) == 16
    assert undetected <= 1  # only the far pose
    # issue 14's stable outliers: a frame gets the same verdict in every fold whose training set holds it
    assert all(len(v) == 1 for v in verdicts.values()), {i: v for i, v in verdicts.items() if len(v) > 1}


def test_a_rejected_frame_is_quoted_above_the_stated_threshold(detections: Detections) -> None:
    """The given K (no distortion) forced: border frames are outliers of the rigid chain. Each reject reason
    must quote the residual the verdict was made on (above the threshold it states); it quoted the refit's
    prediction of the frame instead ("chain residual 5.0 px > 5.38 px" for frame 11)."""
    det = detections
    opts = SolveOptions(mode=det.mode, K_hint=det.K_given, fix_intrinsics=True, model_fk_errors=False)
    out = solve_chain(det.obs, det.T_hand_in_world, det.image_size, opts)
    rejected = [f for f in out.frames if f.reject_reason and f.reject_reason.startswith("outlier")]
    assert rejected and out.outlier_rule is not None  # the rule fires on this capture with the given K
    for f in rejected:
        quoted, stated = re.search(r"chain residual ([\d.]+) px > ([\d.]+) px", f.reject_reason or "").groups()
        assert float(quoted) > float(stated), f.reject_reason
        assert float(stated) == pytest.approx(out.outlier_rule.threshold_px, abs=0.005)
