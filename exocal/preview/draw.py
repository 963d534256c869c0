"""The preview's pictures (OpenCV only): the frame with detections and numbers, and the coverage map."""

from __future__ import annotations

import cv2
import numpy as np

from exocal.geometry.se3 import Array
from exocal.preview.coverage import TILT_EDGES_DEG, Coverage
from exocal.preview.stats import FrameStats
from exocal.vision.axes import draw_frame_axes

GREEN = (60, 220, 60)
RED = (40, 40, 255)
WHITE = (255, 255, 255)


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, color: tuple[int, int, int] = WHITE) -> None:
    th = max(1, round(2 * scale))
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), th + 2, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, color, th, cv2.LINE_AA)


def stats_lines(stats: FrameStats) -> list[str]:
    """The numbers written on the frame (also what the page shows)."""
    if not stats.found:
        return ["board not found"]
    lines = [
        f"{stats.n_markers} markers, {stats.marker_px:.0f} px" if stats.marker_px else f"{stats.n_markers} markers"
    ]
    if stats.distance_m is not None and stats.residual_px is not None and stats.tilt_deg is not None:
        lines.append(
            f"distance {stats.distance_m:.3f} m, residual {stats.residual_px:.2f} px, tilt {stats.tilt_deg:.0f} deg"
        )
    return lines


def annotate_frame(
    image_bgr: np.ndarray, stats: FrameStats, K: Array, dist: Array, axis_length_m: float = 0.05
) -> np.ndarray:
    """A copy of the frame: detected corners (green quads), the board axes, the numbers in the top-left corner."""
    img = image_bgr.copy()
    scale = max(img.shape[1] / 1280.0, 0.4)
    th = max(1, round(2 * scale))
    flat = np.asarray(stats.image_points_px, dtype=np.float64).reshape(-1, 2)
    for p in flat if not stats.marker_quads else []:  # ChArUco chessboard corners
        cv2.circle(img, (round(p[0]), round(p[1])), 3 * th, GREEN, th, cv2.LINE_AA)
    pts = flat.reshape(-1, 4, 2) if stats.marker_quads else np.zeros((0, 4, 2))
    for quad in pts:
        cv2.polylines(img, [np.round(quad).astype(np.int32)], True, GREEN, th, cv2.LINE_AA)
        cv2.circle(img, (round(quad[0, 0]), round(quad[0, 1])), 2 * th, RED, -1, cv2.LINE_AA)
    if stats.T_board_in_cam is not None:
        draw_frame_axes(img, K, dist, stats.T_board_in_cam, axis_length_m, 2 * th)
    for i, line in enumerate(stats_lines(stats)):
        _text(img, line, (int(12 * scale), int((34 + 36 * i) * scale)), 0.9 * scale, WHITE if stats.found else RED)
    return img


def _heat(counts: Array, cell_px: int) -> np.ndarray:
    """(rows*cell, cols*cell, 3) BGR: grey where never seen, green shades by count."""
    c = np.asarray(counts, dtype=np.float64)
    level = np.clip(np.log1p(c) / np.log1p(max(float(c.max()), 3.0)), 0.0, 1.0)
    img = np.empty((*c.shape, 3), dtype=np.uint8)
    img[...] = (60, 60, 60)
    seen = c > 0
    img[seen] = np.stack([40 + 40 * level[seen], 110 + 145 * level[seen], 40 + 40 * level[seen]], axis=1).astype(
        np.uint8
    )
    big = cv2.resize(img, None, fx=cell_px, fy=cell_px, interpolation=cv2.INTER_NEAREST)
    for k in range(1, c.shape[0]):
        cv2.line(big, (0, k * cell_px), (big.shape[1], k * cell_px), (30, 30, 30), 1)
    for k in range(1, c.shape[1]):
        cv2.line(big, (k * cell_px, 0), (k * cell_px, big.shape[0]), (30, 30, 30), 1)
    return big


def coverage_image(coverage: Coverage, current: FrameStats | None = None) -> np.ndarray:
    """Two panels side by side: image cells seen, tilt bins seen (the current frame outlined in white)."""
    cell = 40
    img_panel = _heat(coverage.image_counts, cell)
    tilt_panel = _heat(coverage.tilt_counts, cell)
    if current is not None and current.tilt_x_deg is not None and current.tilt_y_deg is not None:
        from exocal.preview.coverage import tilt_bin

        bx, by = tilt_bin(current.tilt_x_deg), tilt_bin(current.tilt_y_deg)
        if bx is not None and by is not None:  # rows: tilt about x, cols: tilt about y
            cv2.rectangle(tilt_panel, (by * cell, bx * cell), ((by + 1) * cell - 1, (bx + 1) * cell - 1), WHITE, 2)
    if current is not None and len(current.image_points_px):
        w, h = current.image_size
        hull = cv2.convexHull(
            (np.asarray(current.image_points_px) * [img_panel.shape[1] / w, img_panel.shape[0] / h]).astype(np.int32)
        )
        cv2.polylines(img_panel, [hull], True, WHITE, 2, cv2.LINE_AA)
    head, gap = 34, 20
    h = max(img_panel.shape[0], tilt_panel.shape[0]) + head + 24
    out = np.full((h, img_panel.shape[1] + tilt_panel.shape[1] + 3 * gap, 3), 25, dtype=np.uint8)
    out[head : head + img_panel.shape[0], gap : gap + img_panel.shape[1]] = img_panel
    x2 = 2 * gap + img_panel.shape[1]
    out[head : head + tilt_panel.shape[0], x2 : x2 + tilt_panel.shape[1]] = tilt_panel
    s = coverage.summary()
    _text(out, f"image: {s.image_cells}/{s.image_cells_total} cells", (gap, 24), 0.55)
    _text(out, f"tilt: {s.tilt_bins} bins (rows x, cols y)", (x2, 24), 0.55)
    lo, hi = TILT_EDGES_DEG[0], TILT_EDGES_DEG[-1]
    _text(out, f"{lo:+.0f}", (x2, h - 6), 0.45)
    _text(out, f"{hi:+.0f} deg", (x2 + tilt_panel.shape[1] - 60, h - 6), 0.45)
    return out
