"""The rigid chain's model: stacked observations, the unknowns, and the residuals with their analytic Jacobian.

For frame i with robot motion ``B_i`` a board corner ``X`` (board frame, spec size) is predicted at
``uv = project(K, dist, inv(A) @ B_i @ C @ (s * X))`` (see :mod:`exocal.handeye.chain`, which solves it).
Poses are parametrised locally, ``R = R0 Exp(w)``, ``t = t0 + R0 v``.

Speed: a solve with model selection evaluates these a few hundred times on a few hundred corners, so
each evaluation is a few whole-array operations: the robot motion gathered per corner once per model,
pixels without derivatives for the residuals (:func:`exocal.geometry.projection.project_uv`), and the
Jacobian's rotation columns as row-wise cross products (``a^T hat(p) = (a x p)^T``) followed by one
(2N, 3) x (3, 3) product, not (N, 3, 3) skew matrices multiplied per corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry import se3
from exocal.geometry.projection import INTRINSIC_NAMES, project_camera_points, project_uv
from exocal.geometry.se3 import Array


@dataclass(frozen=True)
class ChainData:
    """All observations, stacked: N corners over F frames."""

    object_points_m: Array  # (N, 3) [m] board frame, spec size
    image_points_px: Array  # (N, 2) [px]
    frame_index: np.ndarray  # (N,) int in [0, F)
    B: Array  # (F, 4, 4) robot motion per frame

    @property
    def n_frames(self) -> int:
        return len(self.B)

    def subset(self, frames: np.ndarray) -> ChainData:
        """Only the given frame numbers (renumbered 0..len(frames)-1): the folds of the model selection."""
        frames = np.asarray(frames, dtype=np.int64)
        remap = -np.ones(self.n_frames, dtype=np.int64)
        remap[frames] = np.arange(len(frames))
        mask = remap[self.frame_index] >= 0
        return ChainData(
            self.object_points_m[mask], self.image_points_px[mask], remap[self.frame_index[mask]], self.B[frames]
        )


@dataclass(frozen=True)
class Unknowns:
    T_cam_in_mount: Array  # (4, 4) [m] ``A``: the camera in the frame it is fixed to
    T_board_in_mount: Array  # (4, 4) [m] ``C``: the board in the frame it is fixed to
    intrinsics: Array  # (9,) see INTRINSIC_NAMES
    board_scale: float = 1.0


def cross_rows(a: Array, p: Array) -> Array:
    """(N, K, 3) rows ``a[n, k] x p[n]`` for (N, K, 3) ``a`` and (N, 3) ``p``: ``a[n] @ hat(p[n])``."""
    a0, a1, a2 = a[:, :, 0], a[:, :, 1], a[:, :, 2]
    q0, q1, q2 = p[:, 0:1], p[:, 1:2], p[:, 2:3]
    out = np.empty_like(a)
    out[:, :, 0] = a1 * q2 - a2 * q1
    out[:, :, 1] = a2 * q0 - a0 * q2
    out[:, :, 2] = a0 * q1 - a1 * q0
    return out


class ChainModel:
    """Residuals and Jacobian of the chain for a choice of free parameters."""

    def __init__(self, data: ChainData, init: Unknowns, free_intrinsics: tuple[int, ...], free_scale: bool) -> None:
        self.data = data
        self.init = init
        self.free_intrinsics = tuple(free_intrinsics)
        self.free_scale = free_scale
        names = [f"cam.w{a}" for a in "xyz"] + [f"cam.v{a}" for a in "xyz"]
        names += [f"board.w{a}" for a in "xyz"] + [f"board.v{a}" for a in "xyz"]
        names += [INTRINSIC_NAMES[i] for i in self.free_intrinsics]
        names += ["board_scale"] if free_scale else []
        self.param_names = tuple(names)
        self._free_intr_index = list(self.free_intrinsics)
        # the robot motion of each corner's frame: (N, 3, 3) rotations, (N, 3) translations [m]
        self._RB = data.B[data.frame_index, :3, :3]
        self._tB = data.B[data.frame_index, :3, 3]

    @property
    def n_params(self) -> int:
        return len(self.param_names)

    def unknowns(self, x: ArrayLike) -> Unknowns:
        x = np.asarray(x, dtype=np.float64)
        A0, C0 = self.init.T_cam_in_mount, self.init.T_board_in_mount
        A = se3.make_T(A0[:3, :3] @ se3.rotvec_to_R(x[0:3]), A0[:3, 3] + A0[:3, :3] @ x[3:6])
        C = se3.make_T(C0[:3, :3] @ se3.rotvec_to_R(x[6:9]), C0[:3, 3] + C0[:3, :3] @ x[9:12])
        intr = self.init.intrinsics.copy()
        k = 12 + len(self.free_intrinsics)
        intr[self._free_intr_index] = x[12:k]
        s = float(x[k]) if self.free_scale else self.init.board_scale
        return Unknowns(A, C, intr, s)

    def x0(self) -> Array:
        x = np.zeros(self.n_params)
        x[12 : 12 + len(self.free_intrinsics)] = self.init.intrinsics[self._free_intr_index]
        if self.free_scale:
            x[-1] = self.init.board_scale
        return x

    def points(self, u: Unknowns) -> tuple[Array, Array, Array]:
        """(scaled board points (N, 3) [m], robot motion rotations (N, 3, 3), camera-frame points (N, 3) [m])."""
        Xs = u.board_scale * self.data.object_points_m
        X_fixed = Xs @ u.T_board_in_mount[:3, :3].T + u.T_board_in_mount[:3, 3]
        RB = self._RB
        W = np.einsum("nij,nj->ni", RB, X_fixed) + self._tB
        P = (W - u.T_cam_in_mount[:3, 3]) @ u.T_cam_in_mount[:3, :3]
        return Xs, RB, P

    def residuals(self, x: ArrayLike) -> Array:
        u = self.unknowns(x)
        _, _, P = self.points(u)
        if np.any(P[:, 2] <= 1e-6):
            return np.full(2 * len(P), 1e6)
        return (project_uv(P, u.intrinsics) - self.data.image_points_px).reshape(-1)

    def jacobian(self, x: ArrayLike) -> Array:
        """(2N, P) d(residuals)/d(x)."""
        return self.linearisation(x).J

    def linearisation(self, x: ArrayLike) -> Linearisation:
        """The Jacobian at ``x`` with the per-corner terms it is built from (see :class:`Linearisation`)."""
        x = np.asarray(x, dtype=np.float64)
        u = self.unknowns(x)
        Xs, RB, P = self.points(u)
        proj = project_camera_points(P, u.intrinsics, intrinsics_jacobian=bool(self.free_intrinsics))
        n = len(P)
        D = proj.d_uv_d_P  # (N, 2, 3)
        RA, RC = u.T_cam_in_mount[:3, :3], u.T_board_in_mount[:3, :3]
        J = np.empty((n, 2, self.n_params))
        # camera: dP/dwA = hat(P) JrA, dP/dvA = -Exp(wA)^T
        J[:, :, 0:3] = (cross_rows(D, P).reshape(-1, 3) @ se3.so3_right_jacobian(x[0:3])).reshape(n, 2, 3)
        J[:, :, 3:6] = (D.reshape(-1, 3) @ -se3.rotvec_to_R(x[0:3]).T).reshape(n, 2, 3)
        # board: with M = RA^T RB, dP/dwC = -M RC hat(Xs) JrC, dP/dvC = M RC0
        DM = (D.reshape(-1, 3) @ RA.T).reshape(n, 2, 3) @ RB
        G = (DM.reshape(-1, 3) @ RC).reshape(n, 2, 3)  # D M RC
        J[:, :, 6:9] = (cross_rows(G, Xs).reshape(-1, 3) @ -se3.so3_right_jacobian(x[6:9])).reshape(n, 2, 3)
        J[:, :, 9:12] = (DM.reshape(-1, 3) @ self.init.T_board_in_mount[:3, :3]).reshape(n, 2, 3)
        k = 12 + len(self.free_intrinsics)
        J[:, :, 12:k] = proj.d_uv_d_intr[:, :, self._free_intr_index]
        if self.free_scale:  # dP/ds = M RC X
            J[:, :, k] = np.einsum("nkj,nj->nk", G, Xs / u.board_scale)
        X_fixed = Xs @ RC.T + u.T_board_in_mount[:3, 3]
        return Linearisation(J.reshape(2 * n, self.n_params), u, P, DM, X_fixed)


@dataclass(frozen=True)
class Linearisation:
    """:meth:`ChainModel.linearisation`: the Jacobian and the per-corner terms of the chain it is built from."""

    J: Array  # (2N, P) d(residuals)/d(x)
    unknowns: Unknowns  # at x
    P_cam_m: Array  # (N, 3) [m] the corners in the camera frame
    d_uv_d_X_fixed: Array  # (N, 2, 3) [px / m] d(uv)/d(X_fixed): the projection's derivative times RA^T RB
    X_fixed_m: Array  # (N, 3) [m] the scaled corners in the board's mount frame (the frame B moves)
