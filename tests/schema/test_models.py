"""schema: every file model round-trips; SPEC examples validate; extra fields and bad matrices."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel, ValidationError

from exocal import schema

I4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
T1 = [[0.0, -1.0, 0.0, 0.1], [1.0, 0.0, 0.0, -0.2], [0.0, 0.0, 1.0, 0.3], [0.0, 0.0, 0.0, 1.0]]  # 90 deg about z
K = [[900.0, 0.0, 640.0], [0.0, 900.0, 360.0], [0.0, 0.0, 1.0]]
DIST = [0.01, -0.02, 0.0, 0.0, 0.0]
SIGMA = {"pos_mm": 0.5, "rot_deg": 0.05, "pos_xyz_mm": [0.3, 0.3, 0.2], "rot_xyz_deg": [0.03, 0.03, 0.02]}
BOARD = {
    "format": "exocal.board/1",
    "name": "hand-4x2",
    "dictionary": "DICT_6X6_250",
    "markers_x": 4,
    "markers_y": 2,
    "marker_length_m": 0.04,
    "marker_separation_m": 0.004,
    "ids": list(range(242, 250)),
}

# SPEC section 4, verbatim
SPEC_CAPTURE = json.loads("""
{
  "format": "exocal.capture/1",
  "mode": "eye_to_hand",
  "board": "even-larger-4x4",
  "camera": {"name": "scene", "image_size": [1920, 1080], "K": null, "dist": null},
  "robot": {"model": "panda", "joint_names": ["panda_joint1", "..."]},
  "frames": [
    {"image": "frames/000.png",
     "T_hand_in_world": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]],
     "joint_positions": [0.0, -0.5, 0.0, -2.2, 0.0, 1.9, 0.8],
     "stamp": "2026-12-12T10:00:00Z"}
  ]
}
""")

# SPEC section 6, verbatim
SPEC_STATION = json.loads("""
{
  "format": "exocal.station/1",
  "world": "arm2",
  "arms": [
    {"name": "arm1", "side": "right", "board": "coarse-3x3-arm1",
     "board_in_base": {"xyz_m": [0.17523, -0.0196, -0.0041], "rpy_rad": [0, 0, 0]},
     "mirror_x": false},
    {"name": "arm2", "side": "left", "board": "coarse-3x3-arm2",
     "board_in_base": {"xyz_m": [0.17523, -0.0196, -0.0041], "rpy_rad": [0, 0, 0]},
     "mirror_x": true}
  ]
}
""")

POOL = {
    "format": "exocal.pool_pnp/1",
    "exocal_version": "0.1.0",
    "arm": "arm1",
    "camera": "scene",
    "T_cam_in_base": T1,
    "K": K,
    "dist": DIST,
    "image_size": [1280, 720],
    "n_frames_seen": 30,
    "n_frames_detected": 28,
    "n_frames_used": 25,
    "pooled_rms_px": 0.21,
    "single_frame_pos_spread_mm": 1.5,
    "uncertainty": SIGMA,
    "frames_used": ["frames/000.png"],
    "T_cam_in_base_pos_err_mm": None,
    "T_cam_in_base_rot_err_deg": None,
    "warnings": [],
}

EXAMPLES: dict[str, dict[str, Any]] = {
    "board": BOARD,
    "intrinsics": {"format": "exocal.intrinsics/1", "K": K, "dist": DIST, "image_size": [1280, 720]},
    "capture": SPEC_CAPTURE,
    "ground_truth": {
        "format": "exocal.ground_truth/1",
        "mode": "eye_to_hand",
        "T_cam_in_world": T1,
        "T_board_in_hand": I4,
        "K": K,
        "dist": DIST,
        "board_scale": 1.0,
    },
    "poses": {"format": "exocal.poses/1", "robot": "panda", "joint_names": ["j1", "j2"], "poses": [[0.0, 0.1]]},
    "calibration": {
        "schema_version": "exocal.calibration/1",
        "exocal_version": "0.1.0",
        "mode": "eye_to_hand",
        "T_cam_world": T1,
        "T_hand_board": I4,
        "K": K,
        "dist": DIST,
        "image_size": [1920, 1080],
        "captured_at": "2026-12-12T10:00:00Z",
        "n_poses_used": 20,
        "rms_reprojection_px": 0.3,
        "T_cam_world_pos_err_mm": 0.8,
        "T_cam_world_rot_err_deg": 0.05,
        "board": BOARD,
        "uncertainty": {"T_cam_world": SIGMA, "T_hand_board": SIGMA},
        "frames": [{"image": "frames/000.png", "used": True, "rms_px": 0.3, "n_corners": 32, "reject_reason": None}],
        "warnings": [],
    },
    "station": SPEC_STATION,
    "pool_pnp": POOL,
    "bimanual": {
        "format": "exocal.bimanual/1",
        "exocal_version": "0.1.0",
        "world": "arm2",
        "arms": {"arm1": POOL, "arm2": {**POOL, "arm": "arm2"}},
        "T_right_base_in_left_base": T1,
        "warnings": [],
    },
    "calibration_results_raiden": {
        "version": "1.0",
        "timestamp": "2026-12-12T10:00:00Z",
        "coordinate_frame": "arm2_arm_base",
        "cameras": {
            "scene__arm1": {
                "type": "exoskeleton",
                "intrinsics": {"camera_matrix": K, "distortion_coeffs": DIST, "image_size": [1280, 720], "source": "x"},
                "num_poses_used": 25,
                "extrinsics": {
                    "rotation_matrix": [row[:3] for row in T1[:3]],
                    "translation_vector": [0.1, -0.2, 0.3],
                    "reference_frame": "arm1_arm_base",
                },
            }
        },
        "quality_metrics": {"rms_px": 0.2, "n": 3, "note": "ok", "missing": None},
        "bimanual_transform": {"right_base_to_left_base": I4},
    },
    "verify": {
        "format": "exocal.verify/1",
        "exocal_version": "0.1.0",
        "calibration": "runs/x/calibration.json",
        "capture": "captures/y",
        "max_rms_px": 1.0,
        "max_err_mm": 3.0,
        "rms_px": 0.4,
        "median_err_mm": 0.9,
        "max_frame_err_mm": 1.8,
        "n_frames": 1,
        "n_failed": 0,
        "passed": True,
        "frames": [
            {
                "image": "frames/000.png",
                "rms_px": 0.4,
                "err_mm": 0.9,
                "along_ray_mm": 0.8,
                "across_ray_mm": 0.3,
                "rot_err_deg": 0.1,
                "n_corners": 32,
                "passed": True,
            }
        ],
    },
    "transforms": {
        "format": "exocal.transforms/1",
        "exocal_version": "0.1.0",
        "source": "runs/x/calibration.json",
        "child_convention": "optical",
        "transforms": [
            {
                "parent": "world",
                "child": "camera_optical_frame",
                "xyz_m": [1.31, 0.74, 0.83],
                "quat_xyzw": [-0.359032, -0.748353, 0.502851, 0.241257],
                "rpy_rad": [-1.958, 0.0, 2.247],
            }
        ],
    },
}


def test_every_file_model_has_an_example() -> None:
    assert set(EXAMPLES) == set(schema.FILE_MODELS)


@pytest.mark.parametrize("name", sorted(schema.FILE_MODELS))
def test_round_trip(name: str) -> None:
    model = schema.FILE_MODELS[name]
    obj = model.model_validate(EXAMPLES[name])
    again = model.model_validate_json(obj.model_dump_json())
    assert again == obj
    assert model.model_validate(json.loads(json.dumps(obj.model_dump(mode="json")))) == obj


def test_spec_capture_example() -> None:
    cap = schema.CaptureManifest.model_validate(SPEC_CAPTURE)
    assert cap.mode == "eye_to_hand" and cap.board == "even-larger-4x4"
    assert cap.camera.image_size == (1920, 1080) and cap.camera.K is None
    assert cap.frames[0].T_hand_in_world == I4 and len(cap.frames[0].joint_positions or []) == 7
    inline = copy.deepcopy(SPEC_CAPTURE)
    inline["board"] = BOARD  # a full BoardSpec object is accepted too
    assert isinstance(schema.CaptureManifest.model_validate(inline).board, schema.BoardSpec)
    minimal = {
        "format": "exocal.capture/1",
        "mode": "eye_in_hand",
        "board": "hand-4x2",
        "camera": {"image_size": [640, 480]},
        "frames": [{"image": "frames/000.png", "joint_positions": [0.0] * 7}],
    }
    assert schema.CaptureManifest.model_validate(minimal).robot is None


def test_spec_station_example() -> None:
    st = schema.StationConfig.model_validate(SPEC_STATION)
    assert st.world == "arm2" and [a.side for a in st.arms] == ["right", "left"]
    assert st.arms[1].mirror_x and st.arms[0].board_in_base.xyz_m == (0.17523, -0.0196, -0.0041)


def test_capture_ignores_extra_fields_everywhere() -> None:
    data = copy.deepcopy(SPEC_CAPTURE)
    data["operator"] = "someone"
    data["camera"]["serial"] = "123"
    data["frames"][0]["exposure_us"] = 8000
    data["robot"]["ip"] = "10.0.0.2"
    cap = schema.CaptureManifest.model_validate(data)
    assert "operator" not in cap.model_dump() and "exposure_us" not in cap.frames[0].model_dump()


@pytest.mark.parametrize("name", sorted(set(schema.FILE_MODELS) - {"capture"}))
def test_other_models_reject_extra_fields(name: str) -> None:
    data = {**EXAMPLES[name], "surprise": 1}
    with pytest.raises(ValidationError, match="surprise"):
        schema.FILE_MODELS[name].model_validate(data)


def _with(model: type[BaseModel], base: dict[str, Any], **changes: Any) -> None:
    model.model_validate({**base, **changes})


@pytest.mark.parametrize(
    "matrix",
    [
        [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]],  # 3x4
        [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],  # scaled
        [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]],  # reflection (det -1)
        [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]],  # bad last row
        [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]],  # ragged
        [[1, 0, 0, 1e300], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],  # finite but absurd translation
        [[1, 0, 0, 1001.0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],  # beyond MAX_TRANSLATION_M
        [[1, 0, 0, float("nan")], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],  # NaN
    ],
)
def test_bad_pose_matrices_rejected(matrix: list[list[float]]) -> None:
    with pytest.raises(ValidationError, match="T_cam_in_world"):
        _with(schema.GroundTruth, EXAMPLES["ground_truth"], T_cam_in_world=matrix)


def test_bad_camera_data_rejected() -> None:
    base = EXAMPLES["intrinsics"]
    with pytest.raises(ValidationError, match="camera matrix"):
        _with(schema.CameraIntrinsics, base, K=[[1, 0], [0, 1]])
    with pytest.raises(ValidationError, match="fx, fy > 0"):
        _with(schema.CameraIntrinsics, base, K=[[-900, 0, 640], [0, 900, 360], [0, 0, 1]])
    with pytest.raises(ValidationError, match="fx, fy > 0"):
        _with(schema.CameraIntrinsics, base, K=[[900, 0, 640], [0, 900, 360], [0, 0, 2]])
    with pytest.raises(ValidationError, match="distortion"):
        _with(schema.CameraIntrinsics, base, dist=[0.1, 0.2, 0.3])
    with pytest.raises(ValidationError, match="width, height"):
        _with(schema.CameraIntrinsics, base, image_size=[0, 720])
    assert schema.CameraIntrinsics.model_validate({k: v for k, v in base.items() if k != "dist"}).dist == [0.0] * 5


def test_board_and_station_constraints() -> None:
    with pytest.raises(ValidationError, match="markers_x"):
        _with(schema.BoardSpec, BOARD, markers_x=0)
    with pytest.raises(ValidationError, match="marker_length_m"):
        _with(schema.BoardSpec, BOARD, marker_length_m=-0.01)
    with pytest.raises(
        ValidationError, match=r"(?s)marker_separation_m.*greater than 0"
    ):  # OpenCV's GridBoard needs a gap
        _with(schema.BoardSpec, BOARD, marker_separation_m=0.0)
    for field, mm in (("marker_length_m", 29.23), ("marker_separation_m", 2.9)):  # a board file in millimetres
        with pytest.raises(
            ValidationError, match=rf"{field} {mm:g}: expected metres, at most 1 m \(millimetres given\?\)"
        ):
            _with(schema.BoardSpec, BOARD, **{field: mm})
    with pytest.raises(ValidationError, match="side"):
        bad = copy.deepcopy(SPEC_STATION)
        bad["arms"][0]["side"] = "middle"
        schema.StationConfig.model_validate(bad)
    with pytest.raises(ValidationError, match="arms"):
        _with(schema.StationConfig, SPEC_STATION, arms=[])
    with pytest.raises(ValidationError, match="mode"):
        _with(schema.CaptureManifest, SPEC_CAPTURE, mode="eye_on_hand")
    with pytest.raises(ValidationError, match="format"):
        _with(schema.CaptureManifest, SPEC_CAPTURE, format="exocal.capture/2")


def test_non_finite_numbers_rejected() -> None:
    cap = EXAMPLES["capture"]
    frames = [dict(cap["frames"][0], joint_positions=[0.0, float("nan"), 0.0, -2.0, 0.0, 1.5, 0.7])]
    with pytest.raises(ValidationError, match=r"frames\.0\.joint_positions\.1"):
        _with(schema.CaptureManifest, cap, frames=frames)
    with pytest.raises(ValidationError, match="finite"):
        _with(schema.CameraIntrinsics, EXAMPLES["intrinsics"], dist=[0.0, float("inf"), 0.0, 0.0, 0.0])
    with pytest.raises(ValidationError, match="finite"):
        _with(schema.PoseList, EXAMPLES["poses"], poses=[[0.0] * 6 + [float("nan")]])
    with pytest.raises(ValidationError, match=r"xyz_m\.0"):
        schema.PoseXyzRpy.model_validate({"xyz_m": [float("nan"), 0, 0], "rpy_rad": [0, 0, 0]})


@pytest.mark.parametrize(
    ("mode", "null"),
    [("eye_to_hand", "T_cam_world"), ("eye_to_hand", "T_hand_board")],
)
def test_calibration_refuses_a_null_pose_of_its_mode(mode: str, null: str) -> None:
    base = EXAMPLES["calibration"]
    assert base["mode"] == mode
    with pytest.raises(ValidationError, match=rf"field '{null}': expected a 4x4 pose"):
        _with(schema.CalibrationResult, base, **{null: None})


def test_eye_in_hand_calibration_needs_its_own_poses() -> None:
    base = {k: v for k, v in EXAMPLES["calibration"].items() if k not in ("T_cam_world", "T_hand_board")}
    eye = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]
    ok = {**base, "mode": "eye_in_hand", "T_cam_hand": eye, "T_world_board": eye}
    schema.CalibrationResult.model_validate(ok)
    with pytest.raises(ValidationError, match="field 'T_world_board': expected a 4x4 pose"):
        schema.CalibrationResult.model_validate({**ok, "T_world_board": None})


def test_every_field_of_the_solve_and_verify_outputs_is_described_in_formats_md() -> None:
    """docs/formats.md names each field a lab reads in calibration.json and verify.json (issue 14 added the model
    selection, the outlier threshold and verify's own gate: they were in the files but not in the docs)."""
    from exocal.schema import CalibrationResult, VerifyResult
    from exocal.schema.calibration import FrameResult, ModelScore, ModelSelection, VerifyThresholds
    from exocal.schema.verify import VerifyFrame

    doc = (Path(__file__).resolve().parents[2] / "docs" / "formats.md").read_text()
    models = (CalibrationResult, FrameResult, ModelSelection, ModelScore, VerifyThresholds, VerifyResult, VerifyFrame)
    missing = {m.__name__: [f for f in m.model_fields if f"`{f}`" not in doc] for m in models}
    assert not any(missing.values()), missing


def test_a_model_score_names_an_fk_prior_for_the_fk_error_model_only():
    from exocal.schema.calibration import ModelScore

    row = {"intrinsics": "k1k2", "board_scale": "fixed", "heldout_rms_px": 0.4, "in_sample_rms_px": 0.3, "chosen": True}
    assert ModelScore(robot="fk_errors", fk_prior="joints", **row).fk_prior == "joints"
    assert ModelScore(robot="fk_errors", **row).fk_prior is None  # a file from before it was recorded
    with pytest.raises(ValidationError, match="rigid-chain candidate"):
        ModelScore(robot="rigid", fk_prior="joints", **row)


@pytest.mark.parametrize(
    ("stamp", "kept"),
    [("2026-12-12T10:00:00Z", "2026-12-12T10:00:00Z"), ("2026-12-12t10:00:00.123456z", "2026-12-12t10:00:00.123456z"),
     ("2026-12-12T10:00:00+02:00", "2026-12-12T10:00:00+02:00"), ("", None), ("  ", None), (None, None)],
)  # fmt: skip
def test_a_frame_stamp_is_iso_8601_or_none(stamp: str | None, kept: str | None) -> None:
    """Kept as written (SPEC 4); a trailing Z is read on Python 3.10 too; an empty stamp is no stamp."""
    from exocal.schema.capture import FrameRecord

    assert FrameRecord(image="frames/000.png", stamp=stamp).stamp == kept


@pytest.mark.parametrize("stamp", ["yesterday", "2026-13-01T00:00:00Z", "Z", "1702720000.5"])
def test_a_frame_stamp_that_is_not_iso_8601_is_refused(stamp: str) -> None:
    from exocal.schema.capture import FrameRecord

    with pytest.raises(ValidationError, match="expected an ISO-8601 time like 2026-12-12T10:00:00Z"):
        FrameRecord(image="frames/000.png", stamp=stamp)
