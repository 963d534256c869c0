"""Board presets, object points in the exocal board frame, and id-collision checks.

Board frame (docs/formats.md): origin at the centre of the marker area (of a
ChArUco board: of its chessboard area), x along the printed rows to the right,
y up the printed image, z out of the printed face. Marker corners are listed in
ArUco order: top-left, top-right, bottom-right, bottom-left as printed.

The observations of a grid board are its marker corners (4 per marker id); those
of a ChArUco board are its inner chessboard corners (1 per corner id, see
:mod:`exocal.boards.charuco`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydantic import ValidationError

from exocal.boards import charuco
from exocal.errors import BoardError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.schema.json_io import load_model, validation_message

_PKG = Path(__file__).resolve().parents[1]
#: Preset JSONs: ``boards/`` of the source tree, or ``exocal/presets`` inside a wheel.
BOARDS_DIR = _PKG / "presets" if (_PKG / "presets").is_dir() else _PKG.parent / "boards"


def preset_names() -> list[str]:
    return sorted(p.stem for p in BOARDS_DIR.glob("*.json"))


def load_board(name_or_path: str | Path | BoardSpec) -> BoardSpec:
    """A preset name, a path to a BoardSpec JSON, or a BoardSpec; validated."""
    if isinstance(name_or_path, BoardSpec):
        spec = name_or_path
    else:
        text = str(name_or_path)
        preset = BOARDS_DIR / f"{text}.json"
        if preset.is_file():
            spec = load_model(BoardSpec, preset)
        elif text.endswith(".json") or Path(text).is_file():
            spec = load_model(BoardSpec, text)
        else:
            raise BoardError(
                f"unknown board '{text}': expected a preset name or a BoardSpec JSON path; "
                f"presets: {', '.join(preset_names())}"
            )
    check_board(spec)
    return spec


def board_from_dict(data: object, where: str) -> BoardSpec:
    try:
        return BoardSpec.model_validate(data)
    except ValidationError as exc:
        raise BoardError(f"{where}: not a valid BoardSpec: {validation_message(exc)}") from exc


def dictionary_names() -> list[str]:
    return sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_"))


def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if code is None:
        raise BoardError(f"unknown ArUco dictionary '{name}': expected one of {', '.join(dictionary_names())}")
    return cv2.aruco.getPredefinedDictionary(code)


def _grid(spec: BoardSpec) -> tuple[int, int, float]:
    """(markers_x, markers_y, marker_separation_m) of a grid spec."""
    if spec.kind != "grid" or spec.markers_x is None or spec.markers_y is None or spec.marker_separation_m is None:
        raise BoardError(f"board '{spec.name or 'board'}' is a {spec.kind} board, not a grid board")
    return spec.markers_x, spec.markers_y, spec.marker_separation_m


def n_markers(spec: BoardSpec) -> int:
    if spec.kind == "charuco":
        return charuco.n_markers(spec)
    mx, my, _ = _grid(spec)
    return mx * my


def gap_m(spec: BoardSpec) -> float:
    """White gap [m] from a marker's edge to the next dark print: a grid board's separation, a ChArUco
    marker's margin inside its square."""
    if spec.kind == "charuco":
        _, _, length = charuco.squares(spec)
        return (length - spec.marker_length_m) / 2.0
    return _grid(spec)[2]


def points_per_id(spec: BoardSpec) -> int:
    """Observed points per observation id: 4 marker corners (grid) or 1 chessboard corner (ChArUco)."""
    return 1 if spec.kind == "charuco" else 4


def check_board(spec: BoardSpec) -> None:
    """Raise :class:`BoardError` for inconsistent ids or a dictionary too small for them."""
    label = spec.name or "board"
    n = n_markers(spec)
    if len(spec.ids) != n:
        if spec.kind == "charuco":
            layout = f"{spec.squares_x}x{spec.squares_y} ChArUco board has {n} markers and needs {n} ids"
        else:
            layout = f"{spec.markers_x}x{spec.markers_y} grid needs {n} ids"
        raise BoardError(f"{label}: {layout}, got {len(spec.ids)}")
    if len(set(spec.ids)) != n:
        raise BoardError(f"{label}: ids must be distinct, got duplicates in {spec.ids}")
    size = get_dictionary(spec.dictionary).bytesList.shape[0]
    bad = [i for i in spec.ids if not 0 <= i < size]
    if bad:
        raise BoardError(f"{label}: ids {bad} are outside {spec.dictionary} (0..{size - 1})")


def check_disjoint(boards: dict[str, BoardSpec]) -> None:
    """Refuse boards in one station or capture that share marker ids (docs/formats.md)."""
    names = list(boards)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            common = sorted(set(boards[a].ids) & set(boards[b].ids))
            if common and boards[a].dictionary == boards[b].dictionary:
                raise BoardError(
                    f"boards '{a}' and '{b}' share marker ids {common[0]}..{common[-1]} "
                    f"({len(common)} ids): boards seen together must have disjoint ids; pick another preset",
                    boards=(a, b),
                    ids=common,
                )


def extent_m(spec: BoardSpec) -> tuple[float, float]:
    """(width, height) [m] of the marker area (of a ChArUco board: of the chessboard area)."""
    if spec.kind == "charuco":
        return charuco.extent_m(spec)
    mx, my, sep = _grid(spec)
    step = spec.marker_length_m + sep
    return mx * step - sep, my * step - sep


@dataclass(frozen=True)
class BoardGeometry:
    """Marker corners and observation points of one board in the exocal board frame."""

    spec: BoardSpec
    corners_by_id: dict[int, Array]  # marker id -> (4, 3) [m]
    chessboard_corners: Array | None = None  # ChArUco: (C, 3) [m] by chessboard corner id

    @property
    def all_corners(self) -> Array:
        """(4 * n_markers, 3) [m] marker corners, markers in id order of the spec."""
        return np.concatenate([self.corners_by_id[i] for i in self.spec.ids])

    @property
    def points(self) -> Array:
        """(N, 3) [m] every observation point: marker corners (grid) or chessboard corners (ChArUco)."""
        return self.all_corners if self.chessboard_corners is None else self.chessboard_corners

    @property
    def point_ids(self) -> np.ndarray:
        """(N / points_per_id,) int observation ids of :attr:`points`: marker ids or chessboard corner ids."""
        if self.chessboard_corners is None:
            return np.asarray(self.spec.ids, dtype=np.int64)
        return np.arange(len(self.chessboard_corners), dtype=np.int64)

    def marker_points(self, marker_ids: np.ndarray) -> Array:
        """(4 * len(ids), 3) [m] corners of markers (each must be on this board)."""
        return np.concatenate([self.corners_by_id[int(i)] for i in marker_ids]).reshape(-1, 3)

    def object_points(self, ids: np.ndarray) -> Array:
        """Board-frame points [m] of observation ids: (4 * len(ids), 3) marker corners of a grid board,
        (len(ids), 3) chessboard corners of a ChArUco board."""
        if self.chessboard_corners is None:
            return self.marker_points(ids)
        return self.chessboard_corners[np.asarray(ids, dtype=np.int64).reshape(-1)].reshape(-1, 3)


def geometry(spec: BoardSpec, scale: float = 1.0) -> BoardGeometry:
    """Board corners, optionally scaled (a board printed at ``scale`` x spec size)."""
    if spec.kind == "charuco":
        cv = cv_charuco_board(spec)
        markers = {i: c * scale for i, c in charuco.marker_corners(spec, cv).items()}
        return BoardGeometry(spec, markers, charuco.chessboard_corners(spec) * scale)
    mx, _, sep = _grid(spec)
    width, height = extent_m(spec)
    length = spec.marker_length_m
    step = length + sep
    corners: dict[int, Array] = {}
    for k, marker_id in enumerate(spec.ids):
        row, col = divmod(k, mx)
        x0 = -width / 2.0 + col * step
        y0 = height / 2.0 - row * step
        c = np.array([[x0, y0, 0.0], [x0 + length, y0, 0.0], [x0 + length, y0 - length, 0.0], [x0, y0 - length, 0.0]])
        corners[marker_id] = c * scale
    return BoardGeometry(spec=spec, corners_by_id=corners)


def cv_grid_board(spec: BoardSpec) -> cv2.aruco.GridBoard:
    """OpenCV GridBoard (for drawing and printing; its object frame is OpenCV's)."""
    mx, my, sep = _grid(spec)
    return cv2.aruco.GridBoard(
        (mx, my),
        spec.marker_length_m,
        sep,
        get_dictionary(spec.dictionary),
        np.asarray(spec.ids, dtype=np.int32),
    )


def cv_charuco_board(spec: BoardSpec) -> cv2.aruco.CharucoBoard:
    """OpenCV CharucoBoard of a ChArUco spec (its object frame is OpenCV's, see :mod:`exocal.boards.charuco`)."""
    return charuco.cv_board(spec, get_dictionary(spec.dictionary))


def cv_board(spec: BoardSpec) -> cv2.aruco.Board:
    """OpenCV's board of either kind: a GridBoard or a CharucoBoard (its object frame is OpenCV's)."""
    if spec.kind == "charuco":
        return cv_charuco_board(spec)
    return cv_grid_board(spec)


def board_image(spec: BoardSpec, px_per_m: float) -> np.ndarray:
    """Grayscale image (uint8) of the marker (ChArUco: chessboard) area, no margin, at ``px_per_m``.

    The image's top-left pixel is the board's (-x, +y) corner.
    """
    if spec.kind == "charuco":
        return charuco.image(spec, cv_charuco_board(spec), px_per_m)
    width, height = extent_m(spec)
    size = (round(width * px_per_m), round(height * px_per_m))
    return cv_grid_board(spec).generateImage(size, marginSize=0, borderBits=1)


def spec_json(spec: BoardSpec) -> str:
    return json.dumps(spec.model_dump(mode="json"), indent=2) + "\n"
