"""Marker corners from fitted border edges (less biased than corner-window refinement).

OpenCV's corner refinement looks at a window around each marker corner; on small markers
(~30 px, cells ~4 px) that window sees the marker's inner bits, which pulls each corner by a
fixed, id-dependent offset. Measured corner error vs truth on the 1080p YAM render (3x3
board, ~30 px markers, camera ~1.2 m): cornerSubPix 0.59 px RMS, detect.py's "edge" refit
0.22 px, this refit 0.026 px (and 0.6-0.8 px vs 0.05 px on a supersampled synthetic view).
Those offsets repeat in every frame of a static scene, so pooling cannot average them away.
Here each marker's four outer border edges (dark inside, white outside) are located along
their normals at sub-pixel precision (centroid of the positive intensity gradient in a +-2 px
band, away from the corners), a line is fitted to each edge, and the corners are the
intersections of adjacent lines. A marker whose edges are not clean (occlusion, no white
outside) keeps its original corners.
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from exocal.detect import BoardObservation, to_gray
from exocal.se3 import Array

#: Half-width [px] of the band searched along each edge normal.
HALF_WIDTH_PX = 2.0
#: Samples along each edge (between 12 % and 88 % of its length).
N_SAMPLES = 24
#: A refined corner further than this [px] from the detector's is rejected (marker kept as is).
MAX_SHIFT_PX = 1.5


def _fit_edges(gray: np.ndarray, quads: Array) -> tuple[Array, np.ndarray]:
    """(M, 4, 2) corners from the border edges of (M, 4, 2) [px] quads, and a (M,) bool mask of clean fits."""
    m = len(quads)
    a = quads
    b = np.roll(quads, -1, axis=1)  # edge i runs from corner i to corner i + 1
    vec = b - a  # (M, 4, 2)
    length = np.linalg.norm(vec, axis=2)
    ok = np.all(length >= 4.0, axis=1)
    d = vec / np.maximum(length, 1e-9)[..., None]
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    center = quads.mean(axis=1, keepdims=True)
    flip = np.sum(n * ((a + b) / 2.0 - center), axis=2) < 0
    n[flip] *= -1.0  # outward normal: dark marker border inside, white outside
    s = np.linspace(-HALF_WIDTH_PX, HALF_WIDTH_PX, 17)
    s_mid = (s[:-1] + s[1:]) / 2.0
    t = np.linspace(0.12, 0.88, N_SAMPLES)
    base = a[:, :, None, :] + t[None, None, :, None] * vec[:, :, None, :]  # (M, 4, T, 2)
    pts = base[..., None, :] + s[None, None, None, :, None] * n[:, :, None, None, :]  # (M, 4, T, S, 2)
    flat = pts.reshape(-1, len(s), 2).astype(np.float32)
    prof = cv2.remap(gray, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR).astype(np.float64)
    prof = prof.reshape(m, 4, N_SAMPLES, len(s))
    grad = np.clip(np.diff(prof, axis=3), 0.0, None)
    w = grad.sum(axis=3)
    contrast = prof.max(axis=3) - prof.min(axis=3)
    good = (w > 1e-6) & (contrast > 20.0)  # (M, 4, T)
    ok &= np.all(good.sum(axis=2) >= N_SAMPLES // 2, axis=1)
    offset = (grad * s_mid).sum(axis=3) / np.maximum(w, 1e-9)
    e = base + offset[..., None] * n[:, :, None, :]  # (M, 4, T, 2) edge points
    wt = good.astype(np.float64)
    cnt = np.maximum(wt.sum(axis=2), 1.0)
    mu = (e * wt[..., None]).sum(axis=2) / cnt[..., None]  # (M, 4, 2)
    r = (e - mu[:, :, None, :]) * wt[..., None]
    cov = np.einsum("mktj,mktl->mkjl", r, r)  # (M, 4, 2, 2)
    _, vecs = np.linalg.eigh(cov)
    direction = vecs[..., :, 1]  # principal axis (largest eigenvalue)
    p1, d1 = np.roll(mu, 1, axis=1), np.roll(direction, 1, axis=1)  # edge i - 1 ends at corner i
    p2, d2 = mu, direction
    A = np.stack([d1, -d2], axis=-1)  # (M, 4, 2, 2)
    det = np.linalg.det(A)
    ok &= np.all(np.abs(det) > 1e-6, axis=1)
    A[np.abs(det) <= 1e-6] = np.eye(2)
    k = np.linalg.solve(A, (p2 - p1)[..., None])[..., 0]
    return p1 + k[..., :1] * d1, ok


def refine_corners(image: np.ndarray, corners_px: Array, iterations: int = 2) -> tuple[Array, np.ndarray]:
    """Refine (M, 4, 2) [px] ArUco corners; returns the corners and a (M,) bool mask of refined markers."""
    gray = to_gray(image).astype(np.float32)
    orig = np.array(corners_px, dtype=np.float64).reshape(-1, 4, 2)
    if len(orig) == 0:
        return orig, np.zeros(0, dtype=bool)
    quads, ok = orig.copy(), np.ones(len(orig), dtype=bool)
    for _ in range(iterations):
        quads, ok_i = _fit_edges(gray, np.where(ok[:, None, None], quads, orig))
        ok &= ok_i
    ok &= np.max(np.linalg.norm(quads - orig, axis=2), axis=1) <= MAX_SHIFT_PX
    return np.where(ok[:, None, None], quads, orig), ok


def refine_observation(image: np.ndarray, obs: BoardObservation) -> BoardObservation:
    """The observation with its marker corners refined from the border edges."""
    if len(obs.ids) == 0:
        return obs
    corners, _ = refine_corners(image, obs.image_points_px.reshape(-1, 4, 2))
    return dataclasses.replace(obs, image_points_px=corners.reshape(-1, 2))
