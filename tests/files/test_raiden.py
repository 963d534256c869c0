"""raiden-compatible export: layout, camera pose direction, and the bimanual field's direction."""

from __future__ import annotations

import json
from datetime import datetime, timezone

import numpy as np

from exocal.files import raiden
from exocal.geometry import se3
from exocal.schema import RaidenCalibrationResults

K = np.array([[1400.0, 0.0, 960.0], [0.0, 1400.0, 540.0], [0.0, 0.0, 1.0]])
TOL = 1e-12


def _cam(T_cam_in_base: np.ndarray, arm: str) -> raiden.RaidenCamera:
    return raiden.raiden_camera(T_cam_in_base, K, np.zeros(5), (1920, 1080), arm, 10, "intr.json")


def test_layout_matches_raiden_readers() -> None:
    T = se3.make_T(se3.rpy_to_R([2.2, 0.1, -0.4]), [0.8, -0.3, 1.0])
    rr = raiden.results({"scene": _cam(T, "arm1")}, "arm1_arm_base", {"pooled_rms_px": 0.1},
                        timestamp=datetime(2026, 12, 12, 10, 0, tzinfo=timezone.utc))  # fmt: skip
    d = json.loads(rr.model_dump_json())
    assert set(d) == {"version", "timestamp", "coordinate_frame", "cameras", "quality_metrics", "bimanual_transform"}
    assert d["timestamp"] == "2026-12-12T10:00:00+00:00" and d["bimanual_transform"] is None
    cam = d["cameras"]["scene"]
    assert set(cam) == {"type", "intrinsics", "num_poses_used", "extrinsics"} and cam["type"] == "exoskeleton"
    assert set(cam["intrinsics"]) == {"camera_matrix", "distortion_coeffs", "image_size", "source"}
    assert cam["extrinsics"]["reference_frame"] == "arm1_arm_base"
    # extrinsics hold the camera POSE in the base: X_cam = R^T (X_base - t) is the camera-frame point
    R, t = np.array(cam["extrinsics"]["rotation_matrix"]), np.array(cam["extrinsics"]["translation_vector"])
    p_base = np.array([0.2, 0.1, 0.0])
    np.testing.assert_allclose(R.T @ (p_base - t), se3.transform_points(se3.invert(T), p_base)[0], atol=TOL)
    np.testing.assert_allclose(raiden.T_cam_in_base_from(rr.cameras["scene"]), T, atol=TOL)


def test_bimanual_field_maps_left_base_points_into_right_base() -> None:
    # right base 0.6 m along +y of the left base and turned 180 deg about z
    T_rl = se3.make_T(se3.rpy_to_R([0.0, 0.0, np.pi]), [0.0, 0.6, 0.0])
    rr = raiden.results({}, "arm2_arm_base", {}, T_rl)
    M = np.array(rr.bimanual_transform.right_base_to_left_base)  # type: ignore[union-attr]
    # pinned numbers: inv(T_rl) = Rz(pi) with translation (0, 0.6, 0) (Rz(pi) @ -(0, 0.6, 0))
    np.testing.assert_allclose(M, [[-1, 0, 0, 0], [0, -1, 0, 0.6], [0, 0, 1, 0], [0, 0, 0, 1]], atol=1e-12)
    # the right base's origin, in left-base coordinates, maps to the right-base origin
    np.testing.assert_allclose(M @ [0.0, 0.6, 0.0, 1.0], [0, 0, 0, 1], atol=1e-12)
    # a point 1 m along the left base's +x is 1 m along the right base's -x, 0.6 m along its +y
    np.testing.assert_allclose(M @ [1.0, 0.0, 0.0, 1.0], [-1.0, 0.6, 0.0, 1.0], atol=1e-12)
    back = raiden.T_right_base_in_left_base_from(RaidenCalibrationResults.model_validate(rr.model_dump()))
    np.testing.assert_allclose(back, T_rl, atol=1e-12)


def test_camera_key_names_arm() -> None:
    assert raiden.camera_key("scene", "arm1") == "scene__arm1"
    assert raiden.base_frame_name("left") == "left_arm_base"
