"""Measured edges of a rendered board image: each printed marker's and chessboard square's size [px].

print-board checks its pages with these before writing them: every edge of a margin-free board image
(from :func:`exocal.boards.board_image` at ``px_per_m``) is measured as the dark run it rendered as.
Pure core.
"""

from __future__ import annotations

import numpy as np

from exocal import boards
from exocal.errors import BoardError
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec


def board_label(spec: BoardSpec) -> str:
    """How messages name a board: its quoted name, or "(unnamed BoardSpec)"."""
    return f"'{spec.name}'" if spec.name else "(unnamed BoardSpec)"


def _to_image_px(xy_m: Array, spec: BoardSpec, px_per_m: float) -> Array:
    """(N, 2) board-frame (x, y) [m] -> (N, 2) pixel-edge coordinates of a margin-free board image."""
    w_m, h_m = boards.extent_m(spec)
    return np.column_stack([(xy_m[:, 0] + w_m / 2.0) * px_per_m, (h_m / 2.0 - xy_m[:, 1]) * px_per_m])


def _charuco_marker_edges_px(board_img: np.ndarray, spec: BoardSpec, px_per_m: float) -> Array:
    geo = boards.geometry(spec)
    pad = (float(spec.square_length_m or 0.0) - spec.marker_length_m) / 4.0 * px_per_m  # half the white margin
    h, w = board_img.shape
    out = np.zeros((len(spec.ids), 2))
    for k, marker_id in enumerate(spec.ids):
        box = _to_image_px(geo.corners_by_id[marker_id][:, :2], spec, px_per_m)
        x0, y0 = np.maximum(np.floor(box.min(axis=0) - pad).astype(int), 0)
        x1, y1 = np.ceil(box.max(axis=0) + pad).astype(int)
        dark = board_img[y0 : min(y1, h), x0 : min(x1, w)] < 128
        cols, rows = np.flatnonzero(dark.any(axis=0)), np.flatnonzero(dark.any(axis=1))
        if len(cols) == 0 or len(rows) == 0:
            raise BoardError(f"board {board_label(spec)}: marker {marker_id} did not render")
        out[k] = (cols[-1] - cols[0] + 1, rows[-1] - rows[0] + 1)
    return out


def _run_px(line: np.ndarray, at: int) -> int:
    """Length [px] of the run of dark pixels of a 1D line through index ``at``."""
    dark = line < 128
    if not dark[at]:
        return 0
    lo = at - int(np.argmin(dark[at::-1])) if not dark[: at + 1].all() else -1
    hi = at + int(np.argmin(dark[at:])) if not dark[at:].all() else len(line)
    return hi - lo - 1 if lo >= 0 or hi < len(line) else len(line)


def measure_square_edges_px(board_img: np.ndarray, spec: BoardSpec, px_per_m: float) -> Array:
    """(S, 2) [px] (width, height) of each black chessboard square of a margin-free ChArUco image: the dark
    run through the square's centre row and column (its neighbours across edges are white)."""
    sx, sy, length = int(spec.squares_x or 0), int(spec.squares_y or 0), float(spec.square_length_m or 0.0)
    marker_squares = {
        tuple(np.floor((_to_image_px(c[:, :2], spec, px_per_m).mean(axis=0)) / (length * px_per_m)).astype(int))
        for c in boards.geometry(spec).corners_by_id.values()
    }
    out = []
    for row in range(sy):
        for col in range(sx):
            if (col, row) in marker_squares:
                continue
            cx, cy = int((col + 0.5) * length * px_per_m), int((row + 0.5) * length * px_per_m)
            out.append((_run_px(board_img[cy, :], cx), _run_px(board_img[:, cx], cy)))
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


def measure_marker_edges_px(board_img: np.ndarray, spec: BoardSpec, px_per_m: float) -> Array:
    """(N, 2) [px] (width, height) of the black bounding box of each marker of a margin-free board image.

    Each marker has a black border, so its bounding box is the printed marker square.
    """
    if spec.kind == "charuco":
        return _charuco_marker_edges_px(board_img, spec, px_per_m)
    separation_m, markers_x = float(spec.marker_separation_m or 0.0), int(spec.markers_x or 1)
    step_px = (spec.marker_length_m + separation_m) * px_per_m
    half_gap = separation_m * px_per_m / 2.0
    length_px = spec.marker_length_m * px_per_m
    h, w = board_img.shape
    out = np.zeros((len(spec.ids), 2))
    for k in range(len(spec.ids)):
        row, col = divmod(k, markers_x)
        x0 = max(0, int(np.floor(col * step_px - half_gap)))
        y0 = max(0, int(np.floor(row * step_px - half_gap)))
        x1 = min(w, int(np.ceil(col * step_px + length_px + half_gap)))
        y1 = min(h, int(np.ceil(row * step_px + length_px + half_gap)))
        dark = board_img[y0:y1, x0:x1] < 128
        cols = np.flatnonzero(dark.any(axis=0))
        rows = np.flatnonzero(dark.any(axis=1))
        if len(cols) == 0 or len(rows) == 0:
            raise BoardError(f"board {board_label(spec)}: marker {spec.ids[k]} did not render")
        out[k] = (cols[-1] - cols[0] + 1, rows[-1] - rows[0] + 1)
    return out
