"""Pictures a user checks after a solve or verify (PNG, via OpenCV and matplotlib's Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from exocal.geometry import conventions
from exocal.geometry.se3 import Array
from exocal.schema import json_io as io

GREEN = (60, 220, 60)
RED = (40, 40, 255)
YELLOW = (0, 220, 255)


def write_png(path: Path, image_bgr: np.ndarray) -> None:
    io.atomic_write_with(path, lambda tmp: _imwrite(tmp, image_bgr))


def _imwrite(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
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
) -> np.ndarray:
    """Detected corners (green circles) vs corners predicted through the solved chain (red crosses)."""
    img = image_bgr.copy()
    r = max(3, img.shape[1] // 400)
    obs = np.asarray(observed_px).reshape(-1, 2)
    pred = np.asarray(predicted_px).reshape(-1, 2)
    for q in pred.reshape(-1, 4, 2):
        cv2.polylines(img, [np.round(q).astype(np.int32)], True, RED, 1, cv2.LINE_AA)
    for p in obs:
        cv2.circle(img, (round(p[0]), round(p[1])), r, GREEN, 1, cv2.LINE_AA)
    for p in pred:
        cv2.drawMarker(img, (round(p[0]), round(p[1])), RED, cv2.MARKER_CROSS, 2 * r, 1, cv2.LINE_AA)
    if T_board_in_cam is not None and K is not None:
        rvec, tvec = conventions.T_to_rvec_tvec(T_board_in_cam)
        cv2.drawFrameAxes(img, K, np.zeros(5) if dist is None else dist, rvec, tvec, axis_length_m, 2)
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
    """Render blended over the captured frame, the rendered robot's outline in yellow."""
    out = cv2.addWeighted(captured_bgr, 0.5, rendered_bgr, 0.5, 0.0)
    if robot_mask is not None and robot_mask.any():
        m = robot_mask.astype(np.uint8) * 255
        edges = cv2.morphologyEx(m, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
        out[edges] = YELLOW
    _label(out, title)
    return out


#: Resolution of calibrate_output.png.
SUMMARY_DPI = 80


def side_by_side(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    h = min(a.shape[0], b.shape[0])
    rs = [cv2.resize(x, (int(x.shape[1] * h / x.shape[0]), h)) for x in (a, b)]
    return np.hstack(rs)


def summary_figure(
    path: Path,
    detection_image_bgr: np.ndarray,
    frame_names: Sequence[str],
    frame_rms_px: Sequence[float | None],
    frame_used: Sequence[bool],
    residuals_px: Array,  # (N, 2) of used frames
    T_cam_in_world: Array | None,
    T_board_in_world: Sequence[Array],
    title: str,
) -> None:
    """4 panels: detections; per-frame residual bars (rejected in red); residual scatter; top view."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(16, 10))
    fig.suptitle(title)
    # the panel is ~8 in wide at SUMMARY_DPI: a full-resolution image only costs resampling time
    img = detection_image_bgr
    panel_px = int(8 * SUMMARY_DPI)
    if img.shape[1] > panel_px:
        img = cv2.resize(img, (panel_px, round(img.shape[0] * panel_px / img.shape[1])), interpolation=cv2.INTER_AREA)
    ax[0, 0].imshow(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))
    ax[0, 0].set_title("detections and predicted corners")
    ax[0, 0].axis("off")
    vals = [v if v is not None else 0.0 for v in frame_rms_px]
    colors = ["tab:blue" if u else "tab:red" for u in frame_used]
    ax[0, 1].bar(range(len(vals)), vals, color=colors)
    ax[0, 1].set_xticks(range(len(vals)), [Path(n).stem for n in frame_names], rotation=90, fontsize=7)
    ax[0, 1].set_ylabel("chain RMS [px]")
    ax[0, 1].set_title("per-frame residual (red: rejected)")
    if any(v > 0 for v in vals):
        ax[0, 1].set_yscale("log")
    res = np.asarray(residuals_px).reshape(-1, 2)
    ax[1, 0].scatter(res[:, 0], res[:, 1], s=3, alpha=0.5)
    lim = float(max(np.abs(res).max() if len(res) else 1.0, 0.1)) * 1.1
    ax[1, 0].set_xlim(-lim, lim)
    ax[1, 0].set_ylim(-lim, lim)
    ax[1, 0].set_aspect("equal")
    ax[1, 0].set_xlabel("du [px]")
    ax[1, 0].set_ylabel("dv [px]")
    rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1)))) if len(res) else float("nan")
    ax[1, 0].set_title(f"corner residuals of used frames (RMS {rms:.3f} px)")
    inset = ax[1, 0].inset_axes([0.62, 0.62, 0.36, 0.36])
    inset.hist(np.linalg.norm(res, axis=1), bins=40, color="tab:gray")
    inset.set_title("|residual| [px]", fontsize=7)
    inset.tick_params(labelsize=6)
    a = ax[1, 1]
    a.plot([0], [0], "ks", markersize=10, label="robot base")
    for k, T in enumerate(T_board_in_world):
        a.plot(T[0, 3], T[1, 3], "o", color="tab:green", markersize=4, label="board" if k == 0 else None)
    if T_cam_in_world is not None:
        c = T_cam_in_world[:3, 3]
        z = T_cam_in_world[:3, 2] * 0.3
        a.plot(c[0], c[1], "r^", markersize=10, label="camera")
        a.arrow(c[0], c[1], z[0], z[1], color="r", head_width=0.03)
    a.set_aspect("equal")
    a.set_xlabel("world x [m]")
    a.set_ylabel("world y [m]")
    a.set_title("top view")
    a.legend(loc="best", fontsize=8)
    a.grid(True, alpha=0.3)
    fig.tight_layout()
    io.atomic_write_with(path, lambda tmp: fig.savefig(tmp, dpi=SUMMARY_DPI))
    plt.close(fig)
