"""Detections for the real-data benchmark, all as BoardObservations in the exocal board frame.

* ``exocal``: exocal's own detection of the capture's board (``detect_board``, as ``exocal solve``
  runs it; for a ChArUco board its chessboard corners with the saddle-point refinement);
* ``opencv-charuco``: OpenCV's ``CharucoDetector.detectBoard`` on the image, default parameters,
  its own marker detection and corners (the independent yardstick);
* ``markers``: the ArUco marker corners (4 per marker) of the same ChArUco board, from exocal's
  marker detection (edge-fit corners), as if the board were a grid of its markers.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from exocal import boards
from exocal.files.capture_folder import load_capture, read_image
from exocal.schema import BoardSpec
from exocal.vision import detect
from exocal.vision.detect import BoardObservation

#: Frames with fewer corners than this are left out (as exocal solve's default --min-corners).
MIN_CORNERS = 8


def marker_view(spec: BoardSpec) -> BoardSpec:
    """A grid-kind stand-in for a ChArUco board's markers (the solver reads 4 corners per id and the
    marker length from it); its geometry is never used: object points come from the ChArUco board."""
    ids = list(spec.ids)
    return BoardSpec(
        name=f"{spec.name or 'charuco'} markers",
        dictionary=spec.dictionary,
        markers_x=len(ids),
        markers_y=1,
        marker_length_m=spec.marker_length_m,
        marker_separation_m=boards.gap_m(spec),
        ids=ids,
    )


def observations(folder: Path, detector: str) -> list[BoardObservation | None]:
    cap = load_capture(folder)
    spec = cap.board
    size = tuple(cap.manifest.camera.image_size)
    if detector != "exocal" and spec.kind != "charuco":
        raise ValueError(f"detector {detector!r} needs a ChArUco board, the capture's is a {spec.kind} board")
    chess = boards.charuco.chessboard_corners(spec) if spec.kind == "charuco" else None
    cvb = boards.cv_charuco_board(spec) if spec.kind == "charuco" else None
    marker_obj = boards.charuco.marker_corners(spec, cvb) if cvb is not None else {}
    grid = marker_view(spec) if spec.kind == "charuco" else spec
    out: list[BoardObservation | None] = []
    for p in cap.image_paths:
        img = read_image(p, size)  # type: ignore[arg-type]
        if detector == "exocal":
            o, _ = detect.detect_board(img, spec)
        elif detector == "opencv-charuco":
            assert cvb is not None and chess is not None
            cc, cids, _, _ = cv2.aruco.CharucoDetector(cvb).detectBoard(detect.to_gray(img))
            ids = np.zeros(0, dtype=np.int64) if cids is None else np.asarray(cids, dtype=np.int64).reshape(-1)
            pts = np.zeros((0, 2)) if cc is None else np.asarray(cc, dtype=np.float64).reshape(-1, 2)
            o = BoardObservation(spec, ids, chess[ids], pts)
        else:
            d = detect.detect_markers(img, spec.dictionary, [spec], "edge")
            keep = np.isin(d.ids, np.asarray(spec.ids))
            ids = d.ids[keep]
            obj = np.concatenate([marker_obj[int(i)] for i in ids]) if len(ids) else np.zeros((0, 3))
            o = BoardObservation(
                grid, ids, obj, d.corners_px[keep].reshape(-1, 2), detect.median_marker_px(d.corners_px[keep])
            )
        out.append(o if o.n_corners >= MIN_CORNERS else None)
    return out
