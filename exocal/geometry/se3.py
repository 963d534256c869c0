"""Rigid transforms as 4x4 float64 arrays named ``T_a_in_b``.

``T_a_in_b`` is the pose of frame ``a`` in frame ``b``: ``p_b = T_a_in_b @ p_a``
and ``T_c_in_a = T_b_in_a @ T_c_in_b``. Rotations are (3, 3) arrays, rotation
vectors (3,) [rad], translations (3,) [m]. Quaternion names carry their order.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exocal.geometry import rotations

if TYPE_CHECKING:
    from scipy.spatial.transform import Rotation

Array = NDArray[np.float64]


def _rotation() -> type[Rotation]:
    """scipy's ``Rotation`` class, imported on first use (scipy.spatial costs ~0.5 s of start-up): only
    :func:`random_pose` uses it (its draws are kept so seeded scenes stay the same)."""
    from scipy.spatial import transform

    return transform.Rotation


def make_T(R: ArrayLike, t_m: ArrayLike) -> Array:
    """4x4 pose from a (3, 3) rotation and a (3,) translation [m]."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64)
    T[:3, 3] = np.asarray(t_m, dtype=np.float64).reshape(3)
    return T


def invert(T_a_in_b: ArrayLike) -> Array:
    """``T_b_in_a`` from ``T_a_in_b`` (exact rigid inverse)."""
    T = np.asarray(T_a_in_b, dtype=np.float64)
    R = T[:3, :3]
    return make_T(R.T, -R.T @ T[:3, 3])


def compose(*Ts: ArrayLike) -> Array:
    """Product ``Ts[0] @ Ts[1] @ ...``."""
    out = np.eye(4)
    for T in Ts:
        out = out @ np.asarray(T, dtype=np.float64)
    return out


def transform_points(T_a_in_b: ArrayLike, p_a: ArrayLike) -> Array:
    """Map (N, 3) points [m] in ``a`` to (N, 3) points [m] in ``b``."""
    T = np.asarray(T_a_in_b, dtype=np.float64)
    p = np.asarray(p_a, dtype=np.float64).reshape(-1, 3)
    return p @ T[:3, :3].T + T[:3, 3]


def is_rigid(T: ArrayLike, tol: float = 1e-6) -> bool:
    """True for a 4x4 with an orthonormal, right-handed rotation."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return bool(
        np.allclose(R @ R.T, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], [0, 0, 0, 1], atol=tol)
    )


def rotvec_to_R(rotvec_rad: ArrayLike) -> Array:
    return rotations.rotvec_to_matrix(np.asarray(rotvec_rad, dtype=np.float64).reshape(3))


def R_to_rotvec(R: ArrayLike) -> Array:
    return rotations.matrix_to_rotvec(np.asarray(R, dtype=np.float64).reshape(3, 3))


def T_from_rotvec_t(rotvec_rad: ArrayLike, t_m: ArrayLike) -> Array:
    """4x4 pose from a rotation vector [rad] and translation [m] (OpenCV rvec/tvec)."""
    return make_T(rotvec_to_R(rotvec_rad), t_m)


def T_to_rotvec_t(T: ArrayLike) -> tuple[Array, Array]:
    """(rotvec (3,) [rad], t (3,) [m]) of a 4x4 pose."""
    T = np.asarray(T, dtype=np.float64)
    return R_to_rotvec(T[:3, :3]), T[:3, 3].copy()


def quat_wxyz_to_R(q_wxyz: ArrayLike) -> Array:
    q = np.asarray(q_wxyz, dtype=np.float64).reshape(4)
    return rotations.quat_xyzw_to_matrix(q[[1, 2, 3, 0]])


def R_to_quat_wxyz(R: ArrayLike) -> Array:
    q_xyzw = rotations.matrix_to_quat_xyzw(np.asarray(R, dtype=np.float64).reshape(3, 3))
    return q_xyzw[[3, 0, 1, 2]]  # w >= 0


def quat_xyzw_to_R(q_xyzw: ArrayLike) -> Array:
    """(3, 3) rotation of a unit quaternion in (x, y, z, w) order (ROS, scipy)."""
    return rotations.quat_xyzw_to_matrix(np.asarray(q_xyzw, dtype=np.float64).reshape(4))


def R_to_quat_xyzw(R: ArrayLike) -> Array:
    """(4,) unit quaternion (x, y, z, w) of a rotation, w >= 0."""
    return rotations.matrix_to_quat_xyzw(np.asarray(R, dtype=np.float64).reshape(3, 3))


def rpy_to_R(rpy_rad: ArrayLike) -> Array:
    """Extrinsic x-y-z roll/pitch/yaw [rad]: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rotations.rpy_to_matrix(rpy_rad)


def R_to_rpy(R: ArrayLike) -> Array:
    """Inverse of :func:`rpy_to_R` (extrinsic x-y-z) [rad]."""
    return rotations.matrix_to_rpy(R)


def rotation_angle_rad(R: ArrayLike) -> float:
    """Angle [rad] of a rotation matrix, in [0, pi]."""
    R = np.asarray(R, dtype=np.float64)
    c = (np.trace(R) - 1.0) / 2.0
    s = 0.5 * float(np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]))
    return float(np.arctan2(s, c))  # atan2: exact near 0 and pi, where arccos(c) loses half the digits


def pose_error(T_est: ArrayLike, T_ref: ArrayLike) -> tuple[float, float]:
    """(position error [mm], rotation error [deg]) between two poses of one frame."""
    A = np.asarray(T_est, dtype=np.float64)
    B = np.asarray(T_ref, dtype=np.float64)
    pos_mm = float(np.linalg.norm(A[:3, 3] - B[:3, 3]) * 1000.0)
    rot_deg = float(np.degrees(rotation_angle_rad(A[:3, :3].T @ B[:3, :3])))
    return pos_mm, rot_deg


def mean_rotation(Rs: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """Chordal L2 mean of (N, 3, 3) rotations (optionally weighted)."""
    R = np.asarray(Rs, dtype=np.float64).reshape(-1, 3, 3)
    w = np.ones(len(R)) if weights is None else np.asarray(weights, dtype=np.float64)
    return rotations.mean_matrix(R, w)


def mean_pose(Ts: ArrayLike) -> Array:
    """Mean of (N, 4, 4) poses: chordal rotation mean and arithmetic translation mean."""
    T = np.asarray(Ts, dtype=np.float64).reshape(-1, 4, 4)
    return make_T(mean_rotation(T[:, :3, :3]), T[:, :3, 3].mean(axis=0))


def exp6(xi: ArrayLike) -> Array:
    """Pose(s) from 6-vector(s) ``[rotvec (3) rad, t (3) m]`` (rotation and translation decoupled).

    ``xi`` (6,) -> (4, 4), or batched (F, 6) -> (F, 4, 4): ``R = Exp(rotvec)``, ``t = t``.
    """
    v = np.asarray(xi, dtype=np.float64)
    if v.shape == (6,):
        return make_T(rotvec_to_R(v[:3]), v[3:])
    v = v.reshape(-1, 6)
    out = np.tile(np.eye(4), (len(v), 1, 1))
    out[:, :3, :3] = rotations.rotvec_to_matrix(v[:, :3])
    out[:, :3, 3] = v[:, 3:]
    return out


def log6(T: ArrayLike) -> Array:
    """Inverse of :func:`exp6`: (4, 4) -> (6,), or (F, 4, 4) -> (F, 6) ``[rotvec rad, t m]``."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape == (4, 4):
        r, t = T_to_rotvec_t(T)
        return np.concatenate([r, t])
    T = T.reshape(-1, 4, 4)
    return np.concatenate([rotations.matrix_to_rotvec(T[:, :3, :3]), T[:, :3, 3]], axis=1)


#: Skew matrices, ``hat(a) @ b = a x b``: (3,) -> (3, 3), or batched (N, 3) -> (N, 3, 3).
hat = rotations.hat


def so3_right_jacobian(rotvec_rad: ArrayLike) -> Array:
    """(3, 3) right Jacobian of SO(3) at a rotation vector (3,) [rad]: ``Exp(w + d) ~ Exp(w) Exp(Jr(w) d)``."""
    # scalar arithmetic: the solver calls this twice per Jacobian, ~500 times per solve
    x, y, z = np.asarray(rotvec_rad, dtype=np.float64).reshape(3).tolist()
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    if th < 1e-8:
        a, b = 0.5, 0.0
    else:
        a, b = (1 - math.cos(th)) / th2, (th - math.sin(th)) / (th2 * th)
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    # I - a hat(w) + b hat(w)^2, with hat(w)^2 = w w^T - |w|^2 I
    return np.array(
        [
            [1.0 - b * (yy + zz), a * z + b * xy, -a * y + b * xz],
            [-a * z + b * xy, 1.0 - b * (xx + zz), a * x + b * yz],
            [a * y + b * xz, -a * x + b * yz, 1.0 - b * (xx + yy)],
        ]
    )


def point_right_jacobian(R: ArrayLike, p_a_m: ArrayLike) -> Array:
    """(N, 3, 6) derivative of ``T_a_in_b @ exp6(d) @ p_a`` with respect to ``d = [rot rad, pos m]`` at ``d = 0``.

    ``R`` (3, 3) or (N, 3, 3): the rotation of ``T_a_in_b`` (one per point, or shared); ``p_a_m`` (N, 3) [m]
    points in ``a``. The right perturbation ``exp6(d)`` moves frame ``a`` in its own axes: the columns
    are ``[-R hat(p_a), R]`` [m/rad, m/m].
    """
    p = np.asarray(p_a_m, dtype=np.float64).reshape(-1, 3)
    Rm = np.broadcast_to(np.asarray(R, dtype=np.float64), (len(p), 3, 3))
    return np.concatenate([-(Rm @ hat(p)), Rm], axis=2)


def random_pose(rng: np.random.Generator, max_translation_m: float = 1.0) -> Array:
    """A uniformly random rotation with a uniform translation in a cube [m]."""
    R = _rotation().random(random_state=rng).as_matrix()
    t = rng.uniform(-max_translation_m, max_translation_m, size=3)
    return make_T(R, t)
