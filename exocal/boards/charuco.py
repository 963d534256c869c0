"""ChArUco boards: OpenCV's CharucoBoard for a spec and its geometry in the exocal board frame.

OpenCV's CharucoBoard object frame (origin at the top-left corner of the chessboard, x right,
y down, z into the print) is converted to the exocal board frame (origin at the centre of the
chessboard area, y up, z out of the print) here and only here, through
:func:`exocal.geometry.conventions.T_cvboard_in_board`.

Chessboard corner ids are OpenCV's: row-major over the (squares_x - 1) x (squares_y - 1)
inner corners, top-left first as printed. Marker ids follow ``spec.ids`` in OpenCV's order.
"""

from __future__ import annotations

import cv2
import numpy as np

from exocal.geometry import conventions, se3
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec


def squares(spec: BoardSpec) -> tuple[int, int, float]:
    """(squares_x, squares_y, square_length_m) of a ChArUco spec."""
    if spec.kind != "charuco" or spec.squares_x is None or spec.squares_y is None or spec.square_length_m is None:
        raise ValueError(f"board '{spec.name}' is a {spec.kind} board, not a ChArUco board")
    return spec.squares_x, spec.squares_y, spec.square_length_m


def n_markers(spec: BoardSpec) -> int:
    sx, sy, _ = squares(spec)
    return sx * sy // 2


def n_chessboard_corners(spec: BoardSpec) -> int:
    sx, sy, _ = squares(spec)
    return (sx - 1) * (sy - 1)


def extent_m(spec: BoardSpec) -> tuple[float, float]:
    """(width, height) [m] of the chessboard area."""
    sx, sy, length = squares(spec)
    return sx * length, sy * length


def cv_board(spec: BoardSpec, dictionary: cv2.aruco.Dictionary) -> cv2.aruco.CharucoBoard:
    sx, sy, length = squares(spec)
    board = cv2.aruco.CharucoBoard(
        (sx, sy), length, spec.marker_length_m, dictionary, np.asarray(spec.ids, dtype=np.int32)
    )
    board.setLegacyPattern(spec.legacy_pattern)
    return board


def _to_board_frame(points_cv: Array, spec: BoardSpec, T_cvboard_in_board: Array | None = None) -> Array:
    """(N, 3) [m] points of OpenCV's CharucoBoard object frame in the exocal board frame (``T_cvboard_in_board``:
    the spec's, when the caller has it already)."""
    T = conventions.T_cvboard_in_board(*extent_m(spec)) if T_cvboard_in_board is None else T_cvboard_in_board
    return se3.transform_points(T, np.asarray(points_cv, dtype=np.float64).reshape(-1, 3))


def chessboard_corners(spec: BoardSpec) -> Array:
    """(C, 3) [m] inner chessboard corners in the board frame, indexed by corner id (OpenCV's order:
    row-major, top-left first as printed)."""
    sx, sy, length = squares(spec)
    row, col = np.divmod(np.arange((sx - 1) * (sy - 1)), sx - 1)
    cv = np.column_stack([(col + 1) * length, (row + 1) * length, np.zeros(len(row))])
    return _to_board_frame(cv, spec)


def marker_corners(spec: BoardSpec, board: cv2.aruco.CharucoBoard) -> dict[int, Array]:
    """Marker id -> (4, 3) [m] corners (ArUco order TL, TR, BR, BL as printed) in the board frame.

    OpenCV says which square holds which marker (its float32 object points); the corners are
    recomputed in float64 from the square's centre."""
    _, _, length = squares(spec)
    half = spec.marker_length_m / 2.0
    offsets = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])  # TL, TR, BR, BL, y down
    T = conventions.T_cvboard_in_board(*extent_m(spec))
    ids = np.asarray(board.getIds()).reshape(-1).tolist()
    obj = np.asarray(board.getObjPoints(), dtype=np.float64).reshape(len(ids), 4, 3)
    squares_xy = np.floor(obj[:, :, :2].mean(axis=1) / length)  # (M, 2) the square of each marker
    xy = (squares_xy[:, None, :] + 0.5) * length + offsets  # (M, 4, 2) [m]
    cv = np.concatenate([xy, np.zeros((len(ids), 4, 1))], axis=2)
    return {int(i): _to_board_frame(c, spec, T) for i, c in zip(ids, cv, strict=True)}


def image(spec: BoardSpec, board: cv2.aruco.CharucoBoard, px_per_m: float) -> np.ndarray:
    """Grayscale uint8 image of the chessboard area, no margin; its top-left pixel is the (-x, +y) corner."""
    w, h = extent_m(spec)
    return board.generateImage((round(w * px_per_m), round(h * px_per_m)), marginSize=0, borderBits=1)
