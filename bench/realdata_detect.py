"""Detections for the real-data benchmark: exocal's, OpenCV's ChArUco corners, ArUco marker corners.

The OpenCV paths read the capture's board as a plain dict (SPEC section 3 ChArUco fields) and put
the object points in the exocal board frame (origin at the centre of the chessboard area, y up the
print, z out of it), so every detector's observations feed the same fits.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from exocal.geometry.se3 import Array
from exocal.vision import detect
from exocal.vision.detect import BoardObservation

ROOT = Path(__file__).resolve().parents[1]
#: Frames with fewer corners than this are left out (as exocal solve's default --min-corners).
MIN_CORNERS = 8


def exocal_observations(folder: Path, images: list[Path]) -> list[BoardObservation | None]:
    """exocal's own detection of the capture's board, as ``exocal solve`` runs it."""
    from exocal.files.capture_folder import load_capture, read_image

    cap = load_capture(folder)
    size = tuple(cap.manifest.camera.image_size)
    out: list[BoardObservation | None] = []
    for p in cap.image_paths:
        o, _ = detect.detect_board(read_image(p, size), cap.board)  # type: ignore[arg-type]
        out.append(o if o.n_corners >= MIN_CORNERS else None)
    return out


def board_dict(board: object) -> dict:
    if isinstance(board, str):
        return json.loads((ROOT / "boards" / f"{board}.json").read_text())
    if not isinstance(board, dict):
        raise ValueError(f"board: expected a preset name or a BoardSpec object, got {board!r}")
    return board


def cv_charuco(spec: dict) -> cv2.aruco.CharucoBoard:
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec["dictionary"]))
    ids = spec.get("ids")
    b = cv2.aruco.CharucoBoard(
        (int(spec["squares_x"]), int(spec["squares_y"])),
        float(spec["square_length_m"]),
        float(spec["marker_length_m"]),
        dictionary,
        None if ids is None else np.asarray(ids, dtype=np.int32),
    )
    b.setLegacyPattern(bool(spec.get("legacy_pattern", False)))
    return b


def _to_exocal(points_cv: Array, spec: dict) -> Array:
    """OpenCV ChArUco object frame (top-left origin, y down, z into the print) -> exocal board frame."""
    w = spec["squares_x"] * spec["square_length_m"]
    h = spec["squares_y"] * spec["square_length_m"]
    p = np.asarray(points_cv, dtype=np.float64).reshape(-1, 3)
    return np.column_stack([p[:, 0] - w / 2.0, h / 2.0 - p[:, 1], -p[:, 2]])


def _board_spec(spec: dict):  # type: ignore[no-untyped-def]
    """The exocal BoardSpec of the board (the solver reads its marker length for the print-scale check)."""
    from exocal import boards

    try:
        return boards.board_from_dict(spec, "capture.json board")
    except Exception:  # TEMP until the ChArUco BoardSpec lands (h-charuco): a grid stand-in, same marker size
        return boards.board_from_dict(
            {
                "dictionary": spec["dictionary"],
                "markers_x": 1,
                "markers_y": 1,
                "marker_length_m": spec["marker_length_m"],
                "marker_separation_m": 0.0,
                "ids": [0],
            },
            "stand-in",
        )


def charuco_observations(board: object, images: list[np.ndarray], detector: str) -> list[BoardObservation | None]:
    """``opencv-charuco``: CharucoDetector corners; ``markers``: exocal's marker corners of the same board."""
    spec = board_dict(board)
    if spec.get("kind") != "charuco":
        raise ValueError(f"detector {detector!r} needs a ChArUco board (kind 'charuco'), got {spec.get('kind')!r}")
    cvb = cv_charuco(spec)
    chess = _to_exocal(cvb.getChessboardCorners(), spec)
    marker_ids = np.asarray(cvb.getIds()).reshape(-1)
    marker_obj = {int(i): _to_exocal(c, spec) for i, c in zip(marker_ids, cvb.getObjPoints(), strict=True)}
    bspec = _board_spec(spec)
    out: list[BoardObservation | None] = []
    charuco = cv2.aruco.CharucoDetector(cvb)
    for img in images:
        gray = detect.to_gray(img)
        if detector == "opencv-charuco":
            cc, cids, _, _ = charuco.detectBoard(gray)
            if cids is None or len(cids) < MIN_CORNERS:
                out.append(None)
                continue
            cids = np.asarray(cids).reshape(-1)
            out.append(
                BoardObservation(
                    board=bspec,
                    ids=cids.astype(np.int64),
                    object_points_m=chess[cids],
                    image_points_px=np.asarray(cc, dtype=np.float64).reshape(-1, 2),
                )
            )
        else:
            d = detect.detect_markers(img, spec["dictionary"], None, "edge")
            keep = np.isin(d.ids, marker_ids)
            if 4 * keep.sum() < MIN_CORNERS:
                out.append(None)
                continue
            ids = d.ids[keep]
            out.append(
                BoardObservation(
                    board=bspec,
                    ids=ids,
                    object_points_m=np.concatenate([marker_obj[int(i)] for i in ids]),
                    image_points_px=d.corners_px[keep].reshape(-1, 2),
                    marker_px=detect.median_marker_px(d.corners_px[keep]),
                )
            )
    return out
