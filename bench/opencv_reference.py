"""The OpenCV-only reference of the speed benchmark: read, detect, PnP, calibrateHandEye, write JSON.

A plain script as someone would write it without exocal (it imports only cv2, numpy and the
standard library): every frame of a ChArUco capture folder (capture.json + frames/, SPEC section
4) is read, its ChArUco corners detected with OpenCV's CharucoDetector (default parameters), the
board pose found with solvePnP, and the camera pose solved with calibrateHandEye (eye_to_hand:
the robot poses inverted, as OpenCV's documentation says). K comes from capture.json (or from
calibrateCamera on the detected corners when it has none). Writes OUT/calibration.json.

    python bench/opencv_reference.py CAPTURE OUT
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import numpy as np


def _board(spec: dict) -> cv2.aruco.CharucoBoard:
    if spec.get("kind") != "charuco":
        raise SystemExit(f"the reference script handles ChArUco boards only, got {spec.get('kind')!r}")
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec["dictionary"]))
    ids = np.asarray(spec["ids"], np.int32) if spec.get("ids") else None
    board = cv2.aruco.CharucoBoard(
        (spec["squares_x"], spec["squares_y"]), spec["square_length_m"], spec["marker_length_m"], dictionary, ids
    )
    board.setLegacyPattern(bool(spec.get("legacy_pattern", False)))
    return board


def main(capture: Path, out: Path) -> None:
    manifest = json.loads((capture / "capture.json").read_text())
    board = _board(manifest["board"])
    detector = cv2.aruco.CharucoDetector(board)
    size = tuple(manifest["camera"]["image_size"])
    obj_pts, img_pts, hands = [], [], []
    for frame in manifest["frames"]:
        gray = cv2.imread(str(capture / frame["image"]), cv2.IMREAD_GRAYSCALE)
        corners, ids, _, _ = detector.detectBoard(gray)
        if ids is None or len(ids) < 6:
            continue
        obj, img = board.matchImagePoints(corners, ids)
        obj_pts.append(obj)
        img_pts.append(img)
        hands.append(np.asarray(frame["T_hand_in_world"], np.float64))
    if manifest["camera"].get("K") is not None:
        K = np.asarray(manifest["camera"]["K"], np.float64)
        dist = np.asarray(manifest["camera"].get("dist") or np.zeros(5), np.float64)
    else:
        _, K, dist, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None)
    R_board, t_board, R_hand, t_hand = [], [], [], []
    for obj, img, T_hand_in_world in zip(obj_pts, img_pts, hands, strict=True):
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, dist)
        if not ok:
            continue
        R_board.append(cv2.Rodrigues(rvec)[0])
        t_board.append(tvec)
        T = T_hand_in_world if manifest["mode"] == "eye_in_hand" else np.linalg.inv(T_hand_in_world)
        R_hand.append(T[:3, :3])
        t_hand.append(T[:3, 3:4])
    R, t = cv2.calibrateHandEye(R_hand, t_hand, R_board, t_board, method=cv2.CALIB_HAND_EYE_TSAI)
    T_cam = np.eye(4)
    T_cam[:3, :3], T_cam[:3, 3] = R, t.ravel()
    key = "T_cam_in_hand" if manifest["mode"] == "eye_in_hand" else "T_cam_in_world"
    out.mkdir(parents=True, exist_ok=True)
    result = {"mode": manifest["mode"], key: T_cam.tolist(), "K": K.tolist(), "n_frames": len(R_board)}
    (out / "calibration.json").write_text(json.dumps(result, indent=1))
    print(f"wrote {out / 'calibration.json'} ({len(R_board)} frames)")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]))
