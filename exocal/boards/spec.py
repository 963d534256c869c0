"""Board presets, object points in the exocal board frame, and id-collision checks.

Board frame (docs/formats.md): origin at the centre of the marker area, x along
the printed rows to the right, y up the printed image, z out of the printed
face. Marker corners are listed in ArUco order: top-left, top-right,
bottom-right, bottom-left as printed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydantic import ValidationError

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


def check_board(spec: BoardSpec) -> None:
    """Raise :class:`BoardError` for inconsistent ids or a dictionary too small for them."""
    label = spec.name or "board"
    n = spec.markers_x * spec.markers_y
    if len(spec.ids) != n:
        raise BoardError(f"{label}: {spec.markers_x}x{spec.markers_y} grid needs {n} ids, got {len(spec.ids)}")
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
    """(width, height) [m] of the marker area."""
    step = spec.marker_length_m + spec.marker_separation_m
    return (
        spec.markers_x * step - spec.marker_separation_m,
        spec.markers_y * step - spec.marker_separation_m,
    )


@dataclass(frozen=True)
class BoardGeometry:
    """Marker corners of one board in the exocal board frame."""

    spec: BoardSpec
    corners_by_id: dict[int, Array]  # id -> (4, 3) [m]

    @property
    def all_corners(self) -> Array:
        """(4 * n_markers, 3) [m], markers in id order of the spec."""
        return np.concatenate([self.corners_by_id[i] for i in self.spec.ids])

    def object_points(self, ids: np.ndarray) -> Array:
        """(4 * len(ids), 3) [m] for detected marker ids (each must be on this board)."""
        return np.concatenate([self.corners_by_id[int(i)] for i in ids]).reshape(-1, 3)


def geometry(spec: BoardSpec, scale: float = 1.0) -> BoardGeometry:
    """Board corners, optionally scaled (a board printed at ``scale`` x spec size)."""
    width, height = extent_m(spec)
    length = spec.marker_length_m
    step = length + spec.marker_separation_m
    corners: dict[int, Array] = {}
    for k, marker_id in enumerate(spec.ids):
        row, col = divmod(k, spec.markers_x)
        x0 = -width / 2.0 + col * step
        y0 = height / 2.0 - row * step
        c = np.array([[x0, y0, 0.0], [x0 + length, y0, 0.0], [x0 + length, y0 - length, 0.0], [x0, y0 - length, 0.0]])
        corners[marker_id] = c * scale
    return BoardGeometry(spec=spec, corners_by_id=corners)


def cv_grid_board(spec: BoardSpec) -> cv2.aruco.GridBoard:
    """OpenCV GridBoard (for drawing and printing; its object frame is OpenCV's)."""
    return cv2.aruco.GridBoard(
        (spec.markers_x, spec.markers_y),
        spec.marker_length_m,
        spec.marker_separation_m,
        get_dictionary(spec.dictionary),
        np.asarray(spec.ids, dtype=np.int32),
    )


def board_image(spec: BoardSpec, px_per_m: float) -> np.ndarray:
    """Grayscale image (uint8) of the marker area, no margin, at ``px_per_m``.

    The image's top-left pixel is the board's (-x, +y) corner.
    """
    width, height = extent_m(spec)
    size = (round(width * px_per_m), round(height * px_per_m))
    return cv_grid_board(spec).generateImage(size, marginSize=0, borderBits=1)


def spec_json(spec: BoardSpec) -> str:
    return json.dumps(spec.model_dump(mode="json"), indent=2) + "\n"
