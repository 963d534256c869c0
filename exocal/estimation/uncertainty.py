"""Covariance propagation and 1-sigma summaries of estimated transforms."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.geometry import se3
from exocal.geometry.se3 import Array


@dataclass(frozen=True)
class Sigma:
    """1-sigma of a pose: per-axis and total position [mm] and rotation [deg]."""

    pos_xyz_mm: Array  # (3,)
    rot_xyz_deg: Array  # (3,)

    @property
    def pos_mm(self) -> float:
        return float(np.linalg.norm(self.pos_xyz_mm))

    @property
    def rot_deg(self) -> float:
        return float(np.linalg.norm(self.rot_xyz_deg))

    def as_dict(self) -> dict[str, object]:
        return {
            "pos_mm": self.pos_mm,
            "rot_deg": self.rot_deg,
            "pos_xyz_mm": tuple(float(v) for v in self.pos_xyz_mm),
            "rot_xyz_deg": tuple(float(v) for v in self.rot_xyz_deg),
        }


def numeric_jacobian(f: Callable[[Array], Array], x: ArrayLike, eps: float = 1e-6) -> Array:
    """Central-difference Jacobian (M, N) of ``f: (N,) -> (M,)`` at ``x``."""
    x0 = np.asarray(x, dtype=np.float64).reshape(-1)
    cols = []
    for i in range(len(x0)):
        dx = np.zeros_like(x0)
        dx[i] = eps
        cols.append((np.asarray(f(x0 + dx)) - np.asarray(f(x0 - dx))) / (2 * eps))
    return np.stack(cols, axis=1)


def pose_tangent(T_ref: ArrayLike, T: ArrayLike) -> Array:
    """(6,) ``[rotvec (rad) of R_ref^T R, t - t_ref (m)]``: rotation error in the pose's own frame."""
    A = np.asarray(T_ref, dtype=np.float64)
    B = np.asarray(T, dtype=np.float64)
    return np.concatenate([se3.R_to_rotvec(A[:3, :3].T @ B[:3, :3]), B[:3, 3] - A[:3, 3]])


def sigma_from_cov(cov6: ArrayLike) -> Sigma:
    """Sigma from a (6, 6) covariance of ``[rot (rad), pos (m)]`` (see :func:`pose_tangent`)."""
    C = np.asarray(cov6, dtype=np.float64)
    d = np.sqrt(np.clip(np.diag(C), 0.0, None))
    return Sigma(pos_xyz_mm=d[3:] * 1000.0, rot_xyz_deg=np.degrees(d[:3]))


def propagate_pose(
    T_of_params: Callable[[Array], Array], params: ArrayLike, cov_params: ArrayLike, eps: float = 1e-7
) -> Array:
    """(6, 6) covariance of the pose ``T_of_params(params)`` in its tangent ``[rot, pos]``."""
    p0 = np.asarray(params, dtype=np.float64).reshape(-1)
    T0 = T_of_params(p0)
    J = numeric_jacobian(lambda p: pose_tangent(T0, T_of_params(p)), p0, eps)
    return J @ np.asarray(cov_params) @ J.T


def residual_sigma2(residuals: ArrayLike, n_params: int) -> float:
    """Unbiased residual variance ``SSR / (M - n_params)`` (one value per residual component)."""
    r = np.asarray(residuals, dtype=np.float64).reshape(-1)
    dof = max(len(r) - n_params, 1)
    return float(r @ r / dof)


def cr2_cluster_covariance(J: Array, r: Array, clusters: np.ndarray, JtJ_inv: Array) -> Array:
    """(P, P) CR2 cluster-robust covariance of a least-squares solution (Bell & McCaffrey's bias-reduced sandwich).

    ``J`` (M, P) and ``r`` (M,) at the solution, ``clusters`` (M,) labels (one per
    residual). Each cluster's residuals are corrected by ``(I - H_gg)^(-1/2)`` with
    ``H_gg = J_g (J^T J)^-1 J_g^T`` (its leverage), computed in the rank-P form.
    """
    L = np.linalg.cholesky(JtJ_inv)
    meat = np.zeros_like(JtJ_inv)
    order = np.argsort(clusters, kind="stable")
    labels, starts = np.unique(clusters[order], return_index=True)
    for k in range(len(labels)):
        idx = order[starts[k] : starts[k + 1] if k + 1 < len(labels) else len(order)]
        Jg, rg = J[idx], r[idx]
        Q, sv, _ = np.linalg.svd(Jg @ L, full_matrices=False)  # H_gg = Q diag(sv^2) Q^T
        h = np.clip(sv**2, 0.0, 1.0 - 1e-6)
        rg_adj = rg + Q @ ((1.0 / np.sqrt(1.0 - h) - 1.0) * (Q.T @ rg))
        g = Jg.T @ rg_adj
        meat += np.outer(g, g)
    return np.asarray(JtJ_inv @ meat @ JtJ_inv, dtype=np.float64)


def static_error_covariance(
    J: Array, labels: np.ndarray, JtJ_inv: Array, sigma: float, A: Array | None = None
) -> Array:
    """(P, P) covariance of a least-squares solution from an error that repeats wherever a label repeats.

    ``J`` (M, P) holds the residual rows of ``M / 2`` 2-D observations (x, y interleaved) and ``labels``
    (M / 2,) names the physical point each one sees (a board corner). Each physical point carries one
    error ``b_g`` of ``sigma`` per axis (k axes), independent between points but identical in every
    observation of the point (a corner-fit bias the same in every frame), which moves observation n by
    ``A_n b_g`` (``A`` (M / 2, 2, k); None: the identity, an error in the image). The solution moves by
    ``(J^T J)^-1 sum_g S_g b_g`` with ``S_g = sum_n J_n^T A_n`` over the point's observations. Unlike
    random noise this does not shrink with the number of frames: ``S_g`` grows with them as ``J^T J`` does.
    """
    Jr = np.asarray(J, dtype=np.float64).reshape(len(labels), 2, -1)
    JA = Jr.transpose(0, 2, 1) if A is None else np.einsum("nip,nik->npk", Jr, A)  # (n, P, k)
    _, inv = np.unique(labels, return_inverse=True)
    S = np.zeros((int(inv.max()) + 1 if len(inv) else 0, *JA.shape[1:]))
    np.add.at(S, inv, JA)
    S2 = S.transpose(1, 0, 2).reshape(JA.shape[1], -1)  # (P, G k)
    return np.asarray(sigma**2 * JtJ_inv @ (S2 @ S2.T) @ JtJ_inv, dtype=np.float64)


#: A pattern whose part outside the model's column space is below this fraction of its norm is not sized.
MIN_VISIBLE_PATTERN = 1e-6


def unmodelled_pattern_covariance(
    J: Array, r: Array, patterns: Array, clusters: np.ndarray, JtJ_inv: Array, JtJ_inv_fit: Array | None = None
) -> tuple[Array, Array, Array]:
    """(P, P) covariance of a least-squares solution from static error patterns the model does not carry,
    their sizes estimated from the residuals; also (k,) the estimated sizes and (k,) their 1-sigma.

    ``J`` (M, P) and ``r`` (M,) at the solution, ``patterns`` (M, k): how each residual moves per unit
    of each pattern (e.g. every corner moved out of its marker by one pixel). The part of the patterns
    the model can absorb (``J``'s column space) leaves no trace in the residuals; the rest does, so the
    sizes ``theta`` come from regressing the residuals on the patterns with that part removed, and
    their covariance ``V`` from the residuals of that fit, clustered by ``clusters`` (M,) (frames). A
    static error of that size moves the solution by ``G theta`` with ``G = JtJ_inv J^T patterns``, the same
    whatever the number of observations (``G`` does not shrink as ``J`` grows): the returned covariance is
    ``G (theta theta^T + V) G^T``. ``JtJ_inv_fit`` (default ``JtJ_inv``) is the inverse normal matrix of
    the model the residuals come from (they differ when ``JtJ_inv`` includes priors, e.g. FK errors).
    """
    A = np.asarray(patterns, dtype=np.float64).reshape(len(r), -1)
    fit_inv = JtJ_inv if JtJ_inv_fit is None else JtJ_inv_fit
    MA = A - J @ (fit_inv @ (J.T @ A))  # the patterns' part the model cannot absorb
    return sized_pattern_covariance(A, MA, JtJ_inv @ (J.T @ A), r, clusters)


def sized_pattern_covariance(
    A: Array, MA: Array, G: Array, r: Array, clusters: np.ndarray
) -> tuple[Array, Array, Array]:
    """:func:`unmodelled_pattern_covariance` from its pieces: ``A`` (M, k) the patterns, ``MA`` (M, k) their part
    the fitted model cannot absorb (what shows in the residuals ``r`` (M,)), ``G`` (P, k) the solution's shift
    per unit of each pattern. For models whose absorption is not ``J (J^T J)^-1 J^T`` (e.g. with per-frame
    nuisance parameters eliminated by a Schur complement). Returns (covariance, sizes, their 1-sigma)."""
    A = np.asarray(A, dtype=np.float64).reshape(len(r), -1)
    MA = np.asarray(MA, dtype=np.float64).reshape(len(r), -1)
    # a pattern the model absorbs (almost) entirely leaves no trace to size it by: it gets no size
    seen = np.linalg.norm(MA, axis=0) > MIN_VISIBLE_PATTERN * np.maximum(np.linalg.norm(A, axis=0), 1e-300)
    A, MA = A * seen, MA * seen
    N_inv = np.linalg.pinv(MA.T @ MA, rcond=1e-10, hermitian=True)
    theta = N_inv @ (MA.T @ r)
    r_fit = r - MA @ theta
    _, inv = np.unique(clusters, return_inverse=True)
    S = np.zeros((int(inv.max()) + 1 if len(inv) else 0, A.shape[1]))
    np.add.at(S, inv, MA * r_fit[:, None])
    V = N_inv @ (S.T @ S) @ N_inv
    G = np.asarray(G, dtype=np.float64) * seen
    cov = G @ (np.outer(theta, theta) + V) @ G.T
    return np.asarray(cov, dtype=np.float64), theta, np.sqrt(np.clip(np.diag(V), 0.0, None))
