"""Rotation conversions in numpy: rotation vectors, quaternions, roll/pitch/yaw, means.

Batched where the callers batch: (3,) / (N, 3) rotation vectors [rad], (3, 3) / (N, 3, 3) matrices,
(4,) / (N, 4) quaternions. Quaternion names carry their order (``wxyz`` / ``xyzw``). These replace
scipy's ``Rotation`` on the solve's path: importing ``scipy.spatial`` costs ~0.4 s of start-up, a third
of an OpenCV-only script's whole run (issue 17). Agreement with scipy to ~1e-15 is tested.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def hat(w: ArrayLike) -> Array:
    """Skew matrices, ``hat(a) @ b = a x b``: (3,) -> (3, 3), or batched (N, 3) -> (N, 3, 3)."""
    v = np.asarray(w, dtype=np.float64)
    one = v.shape == (3,)
    v = v.reshape(-1, 3)
    z = np.zeros(len(v))
    H = np.stack(
        [np.stack([z, -v[:, 2], v[:, 1]], 1), np.stack([v[:, 2], z, -v[:, 0]], 1), np.stack([-v[:, 1], v[:, 0], z], 1)],
        1,
    )
    return H[0] if one else H


def rotvec_to_matrix(rotvec_rad: ArrayLike) -> Array:
    """Rodrigues: (3,) -> (3, 3) or (N, 3) -> (N, 3, 3); series coefficients below 1e-4 rad."""
    v = np.asarray(rotvec_rad, dtype=np.float64)
    if v.shape == (3,):
        return _rotvec_to_matrix_one(float(v[0]), float(v[1]), float(v[2]))
    v = v.reshape(-1, 3)
    th2 = np.einsum("ni,ni->n", v, v)
    th = np.sqrt(th2)
    small = th < 1e-4
    safe = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th2 / 6.0 + th2 * th2 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - th2 / 24.0 + th2 * th2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    W = hat(v)  # (N, 3, 3)
    return np.eye(3) + a[:, None, None] * W + b[:, None, None] * (W @ W)


def _rotvec_to_matrix_one(x: float, y: float, z: float) -> Array:
    """The single-vector case in scalar arithmetic (the solver calls it ~10^4 times per solve)."""
    th2 = x * x + y * y + z * z
    if th2 < 1e-8:  # theta < 1e-4 rad: series
        a, b = 1.0 - th2 / 6.0 + th2 * th2 / 120.0, 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a, b = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    return np.array(
        [
            [1.0 - b * (yy + zz), b * xy - a * z, b * xz + a * y],
            [b * xy + a * z, 1.0 - b * (xx + zz), b * yz - a * x],
            [b * xz - a * y, b * yz + a * x, 1.0 - b * (xx + yy)],
        ]
    )


def matrix_to_quat_xyzw(R: ArrayLike) -> Array:
    """(3, 3) -> (4,) or (N, 3, 3) -> (N, 4) unit quaternions (x, y, z, w), w >= 0 (Shepperd's method)."""
    M = np.asarray(R, dtype=np.float64)
    if M.shape == (3, 3):
        return np.array(_quat_xyzw_one(M.tolist()))
    M = M.reshape(-1, 3, 3)
    d = np.stack([M[:, 0, 0], M[:, 1, 1], M[:, 2, 2]], 1)
    tr = d.sum(axis=1)
    pick = np.argmax(np.column_stack([d, tr]), axis=1)  # 0..2: a diagonal entry is largest, 3: the trace
    q = np.empty((len(M), 4))
    for k in range(3):
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        s = pick == k
        if s.any():
            Ms = M[s]
            q[s, i] = 1.0 + 2.0 * Ms[:, i, i] - tr[s]
            q[s, j] = Ms[:, j, i] + Ms[:, i, j]
            q[s, m] = Ms[:, m, i] + Ms[:, i, m]
            q[s, 3] = Ms[:, m, j] - Ms[:, j, m]
    s = pick == 3
    if s.any():
        Ms = M[s]
        q[s, 0] = Ms[:, 2, 1] - Ms[:, 1, 2]
        q[s, 1] = Ms[:, 0, 2] - Ms[:, 2, 0]
        q[s, 2] = Ms[:, 1, 0] - Ms[:, 0, 1]
        q[s, 3] = 1.0 + tr[s]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, 3:] < 0, -1.0, 1.0)
    return q


def _quat_xyzw_one(m: list[list[float]]) -> tuple[float, float, float, float]:
    """Shepperd's method for one matrix (nested lists) in scalar arithmetic, w >= 0."""
    tr = m[0][0] + m[1][1] + m[2][2]
    k = max(range(4), key=lambda i: tr if i == 3 else m[i][i])
    q = [0.0, 0.0, 0.0, 0.0]
    if k == 3:
        q = [m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1], 1.0 + tr]
    else:
        i, j, n = k, (k + 1) % 3, (k + 2) % 3
        q[i], q[j], q[n], q[3] = 1.0 + 2.0 * m[i][i] - tr, m[j][i] + m[i][j], m[n][i] + m[i][n], m[n][j] - m[j][n]
    s = math.copysign(1.0, q[3]) / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return q[0] * s, q[1] * s, q[2] * s, q[3] * s


def quat_xyzw_to_matrix(q_xyzw: ArrayLike) -> Array:
    """(4,) -> (3, 3) or (N, 4) -> (N, 3, 3); the quaternion is normalised first."""
    q = np.asarray(q_xyzw, dtype=np.float64)
    one = q.shape == (4,)
    q = q.reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R[0] if one else R


def matrix_to_rotvec(R: ArrayLike) -> Array:
    """(3, 3) -> (3,) or (N, 3, 3) -> (N, 3) rotation vectors [rad], angle in [0, pi] (via the quaternion)."""
    M = np.asarray(R, dtype=np.float64)
    if M.shape == (3, 3):
        x, y, z, w = _quat_xyzw_one(M.tolist())
        norm = math.sqrt(x * x + y * y + z * z)
        k = 2.0 if norm < 1e-300 else 2.0 * math.atan2(norm, w) / norm
        return np.array([x * k, y * k, z * k])
    q = matrix_to_quat_xyzw(M.reshape(-1, 3, 3))
    s = np.linalg.norm(q[:, :3], axis=1)
    angle = 2.0 * np.arctan2(s, q[:, 3])
    zero = s < 1e-300  # the identity: angle / s -> 2 / w
    scale = np.where(zero, 2.0, angle / np.where(zero, 1.0, s))
    return q[:, :3] * scale[:, None]


def rpy_to_matrix(rpy_rad: ArrayLike) -> Array:
    """Extrinsic x-y-z roll/pitch/yaw (3,) [rad]: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    r, p, y = np.asarray(rpy_rad, dtype=np.float64).reshape(3)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(R: ArrayLike) -> Array:
    """Inverse of :func:`rpy_to_matrix` (3,) [rad], pitch in [-pi/2, pi/2]; at gimbal lock roll is 0."""
    M = np.asarray(R, dtype=np.float64).reshape(3, 3)
    cos_pitch = float(np.hypot(M[0, 0], M[1, 0]))
    pitch = float(np.arctan2(-M[2, 0], cos_pitch))  # atan2, not arcsin: exact near +-pi/2
    if cos_pitch < 1e-9:  # cos(pitch) = 0: only yaw -/+ roll is defined
        return np.array([0.0, pitch, float(np.arctan2(-M[0, 1], M[1, 1]))])
    return np.array([float(np.arctan2(M[2, 1], M[2, 2])), pitch, float(np.arctan2(M[1, 0], M[0, 0]))])


def mean_matrix(Rs: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """(3, 3) chordal L2 mean of (N, 3, 3) rotations: the quaternion that maximises ``sum w (q . q_i)^2``."""
    q = matrix_to_quat_xyzw(np.asarray(Rs, dtype=np.float64).reshape(-1, 3, 3))
    w = np.ones(len(q)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(len(q))
    _vals, vecs = np.linalg.eigh((q * w[:, None]).T @ q)
    return quat_xyzw_to_matrix(vecs[:, -1])
