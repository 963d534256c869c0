"""Vectorised OpenCV camera model (k1, k2, p1, p2, k3) with analytic Jacobians.

Matches ``cv2.projectPoints`` for a zero-skew K and the 5-coefficient
distortion model; used inside the joint refinement where thousands of points
are projected per iteration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry.se3 import Array

#: Intrinsics parameter vector order.
INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")


def intrinsics_vector(K: ArrayLike, dist: ArrayLike) -> Array:
    """(9,) ``[fx, fy, cx, cy, k1, k2, p1, p2, k3]`` from K (3, 3) and OpenCV dist (>= 0 coefficients)."""
    K = np.asarray(K, dtype=np.float64)
    d = np.zeros(5)
    dv = np.asarray(dist, dtype=np.float64).reshape(-1)[:5]
    d[: len(dv)] = dv
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], *d])


def K_dist_from_vector(p: ArrayLike) -> tuple[Array, Array]:
    """Inverse of :func:`intrinsics_vector`: (K (3, 3), dist (5,))."""
    v = np.asarray(p, dtype=np.float64)
    K = np.array([[v[0], 0.0, v[2]], [0.0, v[1], v[3]], [0.0, 0.0, 1.0]])
    return K, v[4:9].copy()


@dataclass(frozen=True)
class Projection:
    uv_px: Array  # (N, 2) [px]
    d_uv_d_P: Array  # (N, 2, 3) [px / m] derivative w.r.t. the camera-frame point
    d_uv_d_intr: Array  # (N, 2, 9) derivative w.r.t. INTRINSIC_NAMES


def _distort(P_cam_m: ArrayLike, intr: ArrayLike) -> tuple[Array, list[float], tuple[Array, ...]]:
    """The shared first half of both projections: (N, 3) points [m], the 9 intrinsics as floats, and the
    per-point (iz, x, y, r2, r4, r6, rad, xd, yd) of the normalised and distorted coordinates."""
    P = np.asarray(P_cam_m, dtype=np.float64).reshape(-1, 3)
    coeffs = np.asarray(intr, dtype=np.float64).tolist()
    _, _, _, _, k1, k2, p1, p2, k3 = coeffs
    X, Y, Z = P[:, 0], P[:, 1], P[:, 2]
    iz = 1.0 / Z
    x, y = X * iz, Y * iz
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    rad = 1.0 + k1 * r2 + k2 * r4 + k3 * r6
    xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return P, coeffs, (iz, x, y, r2, r4, r6, rad, xd, yd)


def project_camera_points(P_cam_m: ArrayLike, intr: ArrayLike, intrinsics_jacobian: bool = True) -> Projection:
    """Project (N, 3) camera-frame points [m] (z > 0) with intrinsics (9,).

    ``intrinsics_jacobian`` False leaves ``d_uv_d_intr`` empty, (N, 2, 0): a solve with fixed intrinsics
    does not need it. The solver calls this ~10^3 times per solve on a few hundred points, so the
    work is written as few whole-array operations (:func:`project_uv` is the pixels alone).
    """
    P, (fx, fy, cx, cy, k1, k2, p1, p2, k3), (iz, x, y, r2, r4, r6, rad, xd, yd) = _distort(P_cam_m, intr)
    n = len(P)
    uv = np.empty((n, 2))
    uv[:, 0] = fx * xd + cx
    uv[:, 1] = fy * yd + cy

    drad = (k1 + 2 * k2 * r2 + 3 * k3 * r4) * 2.0  # d rad / d x = drad * x
    dxd_dx = rad + x * drad * x + 2 * p1 * y + 6 * p2 * x
    dxd_dy = x * drad * y + 2 * p1 * x + 2 * p2 * y
    dyd_dx = y * drad * x + 2 * p1 * x + 2 * p2 * y
    dyd_dy = rad + y * drad * y + 6 * p1 * y + 2 * p2 * x
    # d(uv)/d(x, y) (2 x 2 per point) times d(x, y)/dP = [[iz, 0, -x iz], [0, iz, -y iz]]
    A00, A01, A10, A11 = fx * dxd_dx, fx * dxd_dy, fy * dyd_dx, fy * dyd_dy
    mx, my = -x * iz, -y * iz
    d_uv_d_P = np.empty((n, 2, 3))
    d_uv_d_P[:, 0, 0] = A00 * iz
    d_uv_d_P[:, 0, 1] = A01 * iz
    d_uv_d_P[:, 0, 2] = A00 * mx + A01 * my
    d_uv_d_P[:, 1, 0] = A10 * iz
    d_uv_d_P[:, 1, 1] = A11 * iz
    d_uv_d_P[:, 1, 2] = A10 * mx + A11 * my
    if not intrinsics_jacobian:
        return Projection(uv, d_uv_d_P, np.empty((n, 2, 0)))

    J = np.zeros((n, 2, 9))
    J[:, 0, 0] = xd
    J[:, 1, 1] = yd
    J[:, 0, 2] = 1.0
    J[:, 1, 3] = 1.0
    J[:, 0, 4], J[:, 1, 4] = fx * x * r2, fy * y * r2
    J[:, 0, 5], J[:, 1, 5] = fx * x * r4, fy * y * r4
    J[:, 0, 6], J[:, 1, 6] = fx * 2 * x * y, fy * (r2 + 2 * y * y)
    J[:, 0, 7], J[:, 1, 7] = fx * (r2 + 2 * x * x), fy * 2 * x * y
    J[:, 0, 8], J[:, 1, 8] = fx * x * r6, fy * y * r6
    return Projection(uv, d_uv_d_P, J)


def project_uv(P_cam_m: ArrayLike, intr: ArrayLike) -> Array:
    """(N, 2) [px] pixels of (N, 3) camera-frame points [m] (z > 0): :func:`project_camera_points` without
    its derivatives (the same arithmetic, so the same numbers)."""
    P, (fx, fy, cx, cy, *_), (*_, xd, yd) = _distort(P_cam_m, intr)
    uv = np.empty((len(P), 2))
    uv[:, 0] = fx * xd + cx
    uv[:, 1] = fy * yd + cy
    return uv
