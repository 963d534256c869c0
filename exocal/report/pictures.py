"""Pictures a user checks after a solve or verify (PNG, OpenCV only); each carries a verdict banner."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from exocal.geometry import conventions
from exocal.geometry.se3 import Array
from exocal.report import png_write
from exocal.report.verdict import Verdict, with_banner
from exocal.schema import json_io as io
from exocal.vision.axes import draw_frame_axes

GREEN = (60, 220, 60)
RED = (40, 40, 255)
YELLOW = (0, 220, 255)


def write_png(path: Path, image_bgr: np.ndarray, verdict: Verdict) -> Verdict:
    """Write the image below its PASS / WARN / FAIL banner (temp file, then rename); returns the verdict."""
    pic = with_banner(image_bgr, verdict)
    io.atomic_write_with(path, lambda tmp: _imwrite(tmp, pic))
    return verdict


def _imwrite(path: Path, image: np.ndarray) -> None:
    """The picture as a PNG: exocal's encoder (exocal.report.png_write), OpenCV for what it does not take."""
    data = png_write.encode_png(image)
    if data is not None:
        path.write_bytes(data)
    elif not cv2.imwrite(str(path), image):
        raise OSError(f"cv2.imwrite failed for {path}")


def _label(img: np.ndarray, text: str, row: int = 0) -> None:
    scale = max(img.shape[1] / 1600.0, 0.5)
    y = int((40 + 45 * row) * scale)
    cv2.putText(
        img, text, (int(20 * scale), y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), int(5 * scale) + 1, cv2.LINE_AA
    )
    cv2.putText(
        img,
        text,
        (int(20 * scale), y),
        cv2.FONT_HERSHEY_SIMPLEX,
        scale,
        (255, 255, 255),
        int(2 * scale) + 1,
        cv2.LINE_AA,
    )


def reprojection_image(
    image_bgr: np.ndarray,
    observed_px: Array,  # (N, 2)
    predicted_px: Array,  # (N, 2)
    title: str,
    T_board_in_cam: Array | None = None,
    K: Array | None = None,
    dist: Array | None = None,
    axis_length_m: float = 0.05,
    marker_quads: bool = True,
) -> np.ndarray:
    """Detected corners (green circles) vs corners predicted through the solved chain (red crosses);
    ``marker_quads``: the points are marker corners, 4 per marker (outlined); False for ChArUco corners."""
    img = image_bgr.copy()
    r = max(3, img.shape[1] // 400)
    obs = np.asarray(observed_px).reshape(-1, 2)
    pred = np.asarray(predicted_px).reshape(-1, 2)
    for q in pred.reshape(-1, 4, 2) if marker_quads else []:
        cv2.polylines(img, [np.round(q).astype(np.int32)], True, RED, 1, cv2.LINE_AA)
    for p in obs:
        cv2.circle(img, (round(p[0]), round(p[1])), r, GREEN, 1, cv2.LINE_AA)
    for p in pred:
        cv2.drawMarker(img, (round(p[0]), round(p[1])), RED, cv2.MARKER_CROSS, 2 * r, 1, cv2.LINE_AA)
    if T_board_in_cam is not None and K is not None:
        draw_frame_axes(img, K, dist, T_board_in_cam, axis_length_m, 2)
    err = np.linalg.norm(obs - pred, axis=1) if len(obs) == len(pred) and len(obs) else np.zeros(0)
    _zoom_inset(img, np.vstack([obs, pred]) if len(obs) else pred)
    _label(img, title)
    if len(err):
        _label(
            img, f"green o detected, red + predicted; RMS {np.sqrt(np.mean(err**2)):.2f} px, max {err.max():.2f} px", 1
        )
    return img


def _zoom_inset(img: np.ndarray, points_px: Array, fraction: float = 0.45) -> None:
    """Paste an enlarged crop around ``points_px`` (N, 2) into the image corner farthest from it, framed."""
    if len(points_px) == 0:
        return
    h, w = img.shape[:2]
    lo = np.floor(points_px.min(axis=0)).astype(int)
    hi = np.ceil(points_px.max(axis=0)).astype(int)
    pad = max(int(0.1 * (hi - lo).max()), 10)
    x0, y0 = max(lo[0] - pad, 0), max(lo[1] - pad, 0)
    x1, y1 = min(hi[0] + pad, w), min(hi[1] + pad, h)
    if x1 - x0 < 4 or y1 - y0 < 4:
        return
    crop = img[y0:y1, x0:x1].copy()
    zoom = min(fraction * h / crop.shape[0], fraction * w / crop.shape[1])
    if zoom <= 1.2:
        return  # the board already fills the picture
    big = cv2.resize(crop, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST)
    bh, bw = big.shape[:2]
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    left = 10 if cx > w / 2 else w - bw - 10  # opposite side from the board
    top = h - bh - 10 if cy < h / 2 else 10 + int(0.12 * h)  # below the title lines when at the top
    top = min(max(top, 0), h - bh)
    img[top : top + bh, left : left + bw] = big
    cv2.rectangle(img, (left - 1, top - 1), (left + bw, top + bh), (255, 255, 255), 2)
    cv2.rectangle(img, (x0, y0), (x1, y1), (255, 255, 255), 1)


def overlay_image(
    captured_bgr: np.ndarray, rendered_bgr: np.ndarray, robot_mask: np.ndarray | None, title: str
) -> np.ndarray:
    """Render blended over the captured frame, the rendered robot's outline in yellow.

    The outline is ``outline_px(width)`` thick: still about 3 px when the picture is shown 1000 px wide.
    """
    out = cv2.addWeighted(captured_bgr, 0.5, rendered_bgr, 0.5, 0.0)
    if robot_mask is not None and robot_mask.any():
        m = robot_mask.astype(np.uint8) * 255
        k = outline_px(out.shape[1])
        edges = cv2.morphologyEx(m, cv2.MORPH_GRADIENT, np.ones((k, k), np.uint8)) > 0
        out[edges] = YELLOW
    _label(out, title)
    return out


def outline_px(width_px: int, shown_px: int = 1000, visible_px: int = 3) -> int:
    """Outline thickness [px] that is ``visible_px`` wide when a ``width_px`` picture is shown ``shown_px`` wide."""
    return max(3, int(np.ceil(visible_px * width_px / shown_px)))


def side_by_side(a: np.ndarray, b: np.ndarray, labels: tuple[str, str] | None = None) -> np.ndarray:
    """Two pictures at one height, each labelled in its bottom-left corner, a white gap between them."""
    h = min(a.shape[0], b.shape[0])
    rs = [cv2.resize(x, (int(x.shape[1] * h / x.shape[0]), h)) for x in (a, b)]
    if labels is not None:
        for img, text in zip(rs, labels, strict=True):
            _label(img, text, row=max(int(img.shape[0] / max(img.shape[1] / 1600.0, 0.5) / 45) - 2, 2))
    gap = np.full((h, max(6, h // 150), 3), 255, dtype=np.uint8)
    return np.hstack([rs[0], gap, rs[1]])


def board_view(
    image_bgr: np.ndarray,
    points_px: Array,  # (N, 2) [px] the board's detected corners
    caption: Sequence[str],
    K: Array | None = None,  # (3, 3)
    dist: Array | None = None,
    T_base_in_cam: Array | None = None,  # (4, 4) the robot base, drawn as axes when in front of the camera
    base_label: str = "base",
    axis_length_m: float = 0.15,
) -> np.ndarray:
    """A detection picture: the caption lines at the top, a zoomed inset of the board, the base axes."""
    img = np.ascontiguousarray(image_bgr.copy())
    if T_base_in_cam is not None and K is not None and T_base_in_cam[2, 3] > 0.05:
        Km = np.asarray(K, dtype=np.float64)
        d = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
        rvec, tvec = conventions.T_to_rvec_tvec(T_base_in_cam)
        draw_frame_axes(img, Km, d, T_base_in_cam, axis_length_m, max(3, img.shape[1] // 400))
        o, _ = cv2.projectPoints(np.zeros((1, 1, 3)), rvec, tvec, Km, d)
        u, v = (round(float(c)) for c in o.reshape(2))
        if 0 <= u < img.shape[1] and 0 <= v < img.shape[0]:
            scale = max(img.shape[1] / 1600.0, 0.5)
            cv2.putText(img, base_label, (u + 8, v + int(30 * scale)), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0),
                        int(5 * scale) + 1, cv2.LINE_AA)  # fmt: skip
            cv2.putText(img, base_label, (u + 8, v + int(30 * scale)), cv2.FONT_HERSHEY_SIMPLEX, scale,
                        (255, 255, 255), int(2 * scale) + 1, cv2.LINE_AA)  # fmt: skip
    _zoom_inset(img, np.asarray(points_px, dtype=np.float64).reshape(-1, 2))
    for i, line in enumerate(caption):
        _label(img, line, i)
    return img
