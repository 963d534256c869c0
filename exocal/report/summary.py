"""calibrate_output.png (OpenCV only): detections, per-frame residual bars, a side view, the pose in numbers."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.report.canvas import filled
from exocal.report.verdict import MAX_RMS_PX, WARN_RMS_PX

PANEL = (800, 520)  # (width, height) [px] of each of the 4 panels
BG = (255, 255, 255)
INK = (40, 40, 40)
BLUE = (180, 110, 30)
RED = (50, 50, 220)
ORANGE = (0, 150, 240)
GREEN = (60, 160, 60)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _panel(title: str) -> np.ndarray:
    p = filled(PANEL[1], PANEL[0], BG)
    cv2.putText(p, title, (14, 28), FONT, 0.7, INK, 2, cv2.LINE_AA)
    return p


def _put(p: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.5, color: tuple[int, int, int] = INK) -> None:
    cv2.putText(p, text, (int(org[0]), int(org[1])), FONT, scale, color, 1, cv2.LINE_AA)


def _dashed(p: np.ndarray, y: int, x0: int, x1: int, color: tuple[int, int, int]) -> None:
    for x in range(x0, x1, 14):
        cv2.line(p, (x, y), (min(x + 8, x1), y), color, 2)


def image_panel(image_bgr: np.ndarray) -> np.ndarray:
    p = _panel("detections (green o) and corners through the solved chain (red +)")
    h, w = image_bgr.shape[:2]
    s = min((PANEL[0] - 20) / w, (PANEL[1] - 50) / h)
    small = cv2.resize(image_bgr, (int(w * s), int(h * s)), interpolation=cv2.INTER_AREA)
    y0, x0 = 40, (PANEL[0] - small.shape[1]) // 2
    p[y0 : y0 + small.shape[0], x0 : x0 + small.shape[1]] = small
    return p


def bars_panel(
    names: Sequence[str], rms_px: Sequence[float | None], used: Sequence[bool], outlier_px: float | None
) -> np.ndarray:
    """Linear per-frame RMS bars (red: rejected) with the WARN / FAIL lines and the outlier threshold."""
    p = _panel("per-frame chain RMS [px] (red: rejected)")
    vals = np.array([np.nan if v is None else v for v in rms_px], dtype=np.float64)
    used_vals = vals[np.asarray(used, dtype=bool) & np.isfinite(vals)] if len(vals) else vals
    top = max(1.25 * MAX_RMS_PX, 1.15 * float(used_vals.max()) if len(used_vals) else 0.0)
    x0, x1, y0, y1 = 60, PANEL[0] - 20, 50, PANEL[1] - 70  # plot box
    cv2.rectangle(p, (x0, y0), (x1, y1), INK, 1)

    def y_of(v: float) -> int:
        return int(y1 - (y1 - y0) * min(v, top) / top)

    step = 0.5 if top <= 4 else float(np.ceil(top / 5))
    for t in np.arange(0.0, top + 1e-9, step):
        cv2.line(p, (x0 - 4, y_of(t)), (x0, y_of(t)), INK, 1)
        _put(p, f"{t:.1f}", (8, y_of(t) + 5), 0.45)
    n = max(len(vals), 1)
    bw = (x1 - x0) / n
    for i, (v, u) in enumerate(zip(vals, used, strict=False)):
        if not np.isfinite(v):
            continue
        a, b = int(x0 + i * bw + 0.15 * bw), int(x0 + (i + 1) * bw - 0.15 * bw)
        cv2.rectangle(p, (a, y_of(v)), (max(b, a + 1), y1), BLUE if u else RED, -1)
        if v > top:
            _put(p, f"{v:.0f}", (a, y0 + 14), 0.4, RED)
    for lim, color, label in ((WARN_RMS_PX, ORANGE, "warn"), (MAX_RMS_PX, RED, "fail")):
        _dashed(p, y_of(lim), x0, x1, color)
        _put(p, f"{label} {lim:g} px", (x1 - 110, y_of(lim) - 6), 0.45, color)
    if outlier_px is not None and np.isfinite(outlier_px) and outlier_px < top:
        cv2.line(p, (x0, y_of(outlier_px)), (x1, y_of(outlier_px)), (120, 120, 120), 1)
        _put(p, f"outlier {outlier_px:.2f} px", (x0 + 6, y_of(outlier_px) - 6), 0.45, (120, 120, 120))
    step = max(1, int(np.ceil(n / 20)))
    for i in range(0, len(names), step):
        _put(p, Path(names[i]).stem[:6], (int(x0 + i * bw), y1 + 18 + 14 * ((i // step) % 2)), 0.38)
    return p


def side_panel(T_cam_in_world: Array | None, board_xyz_m: Array) -> np.ndarray:
    """World x (horizontal) against z (height): the robot base, the camera with its height, the boards."""
    p = _panel("side view: world x [m] vs height z [m]")
    pts = [np.zeros(3), *np.asarray(board_xyz_m).reshape(-1, 3)]
    if T_cam_in_world is not None:
        pts.append(T_cam_in_world[:3, 3])
    xyz = np.asarray(pts)
    lo = np.minimum(xyz[:, [0, 2]].min(axis=0), [-0.1, 0.0]) - 0.15
    hi = xyz[:, [0, 2]].max(axis=0) + 0.15
    s = min((PANEL[0] - 80) / (hi[0] - lo[0]), (PANEL[1] - 90) / (hi[1] - lo[1]))

    def px(x: float, z: float) -> tuple[int, int]:
        return int(50 + (x - lo[0]) * s), int(PANEL[1] - 40 - (z - lo[1]) * s)

    cv2.line(p, px(lo[0], 0.0), px(hi[0], 0.0), (150, 150, 150), 1)  # the floor / base plane
    _put(p, "z = 0", px(lo[0], 0.0), 0.4, (120, 120, 120))
    bx, by = px(0.0, 0.0)
    cv2.rectangle(p, (bx - 10, by - 16), (bx + 10, by), INK, -1)
    _put(p, "robot base", (bx - 40, by + 18), 0.45)
    for b in np.asarray(board_xyz_m).reshape(-1, 3):
        cv2.circle(p, px(b[0], b[2]), 4, GREEN, -1, cv2.LINE_AA)
    if T_cam_in_world is not None:
        c = T_cam_in_world[:3, 3]
        cx, cy = px(c[0], c[2])
        cv2.line(p, (cx, cy), (cx, px(c[0], 0.0)[1]), RED, 1)  # the height
        d = T_cam_in_world[:3, 2]
        tip = px(c[0] + 0.25 * d[0], c[2] + 0.25 * d[2])
        cv2.arrowedLine(p, (cx, cy), tip, RED, 2, cv2.LINE_AA, tipLength=0.25)
        cv2.drawMarker(p, (cx, cy), RED, cv2.MARKER_TRIANGLE_UP, 18, 3)
        _put(p, f"camera height {c[2]:.3f} m", (min(cx + 10, PANEL[0] - 230), cy - 12), 0.55, RED)
    _put(p, "green: board positions of the used poses", (14, 52), 0.45, GREEN)
    return p


def pose_panel(T: Array | None, pose_name: str, extra: Sequence[str]) -> np.ndarray:
    """The solved pose as xyz [m], quaternion xyzw and roll-pitch-yaw [deg]."""
    p = _panel(f"the result: {pose_name}")
    lines = list(extra)
    if T is not None:
        t = T[:3, 3]
        w, x, y, z = se3.R_to_quat_wxyz(T[:3, :3])
        q = (x, y, z, w)  # printed xyzw (ROS order)
        rpy = np.degrees(se3.R_to_rpy(T[:3, :3]))
        lines = [
            f"xyz [m]       {t[0]:+.4f} {t[1]:+.4f} {t[2]:+.4f}",
            f"quat xyzw     {q[0]:+.4f} {q[1]:+.4f} {q[2]:+.4f} {q[3]:+.4f}",
            f"rpy [deg]     {rpy[0]:+.2f} {rpy[1]:+.2f} {rpy[2]:+.2f}",
            "",
            *lines,
        ]
    for i, line in enumerate(lines):
        cv2.putText(p, line, (24, 80 + 36 * i), FONT, 0.62, INK, 1, cv2.LINE_AA)
    return p


def summary_image(
    detection_image_bgr: np.ndarray,
    frame_names: Sequence[str],
    frame_rms_px: Sequence[float | None],
    frame_used: Sequence[bool],
    outlier_px: float | None,
    T_cam_in_world: Array | None,
    board_xyz_in_world_m: Array,  # (N, 3) [m]
    T_result: Array | None,
    result_name: str,
    notes: Sequence[str],
) -> np.ndarray:
    """(2 * 520, 2 * 800, 3) BGR: the four panels."""
    top = np.hstack([image_panel(detection_image_bgr), bars_panel(frame_names, frame_rms_px, frame_used, outlier_px)])
    bottom = np.hstack([side_panel(T_cam_in_world, board_xyz_in_world_m), pose_panel(T_result, result_name, notes)])
    out = np.vstack([top, bottom])
    cv2.line(out, (PANEL[0], 0), (PANEL[0], out.shape[0]), (200, 200, 200), 1)
    cv2.line(out, (0, PANEL[1]), (out.shape[1], PANEL[1]), (200, 200, 200), 1)
    return out
