"""Intensity profiles across marker edges (:mod:`exocal.vision.corners`): their offsets and their
sub-pixel mid-level crossings.

A profile is sampled every PROFILE_STEP_PX along the outward normal of a marker edge, from ``-h`` to
``+h`` (``h`` the marker's profile half-length). Its dark -> bright crossing of the level halfway
between the means of its first and last quarters is the edge (with a symmetric blur, the true edge).
:func:`mid_crossings` is the one-profile-set reference; :func:`mid_crossings_all` does every marker's
profiles at once and gives the same numbers.
"""

from __future__ import annotations

import numpy as np

from exocal.geometry.se3 import Array

PROFILE_STEP_PX = 0.05
MIN_CONTRAST_DN = 20.0


def mid_crossings(profiles: Array, s: Array) -> Array:
    """Sub-pixel mid-level crossing (dark -> bright) of each row of (P, S) profiles; NaN where unclear."""
    q = max(profiles.shape[1] // 4, 1)
    lo = profiles[:, :q].mean(axis=1)
    hi = profiles[:, -q:].mean(axis=1)
    mid = 0.5 * (lo + hi)
    up = (profiles[:, :-1] < mid[:, None]) & (profiles[:, 1:] >= mid[:, None])
    out = np.full(len(profiles), np.nan)
    good = (hi - lo >= MIN_CONTRAST_DN) & (up.sum(axis=1) == 1)
    for r in np.flatnonzero(good):
        k = int(np.flatnonzero(up[r])[0])
        f = (mid[r] - profiles[r, k]) / (profiles[r, k + 1] - profiles[r, k])
        out[r] = s[k] + f * (s[k + 1] - s[k])
    return out


def profile_lengths(half_px: Array) -> np.ndarray:
    """(M,) ``len(np.arange(-h, h + 1e-9, PROFILE_STEP_PX))`` of each half-length ``h`` [px]: numpy's own
    length, ``ceil((stop - start) / step)``, in the same float64 operations."""
    h = np.asarray(half_px, dtype=np.float64)
    return np.ceil(((h + 1e-9) - (-h)) / PROFILE_STEP_PX).astype(np.int64)


def profile_offsets(half_px: Array) -> tuple[Array, np.ndarray]:
    """(M, S) offsets [px] across the edge, each row ``np.arange(-h, h + 1e-9, PROFILE_STEP_PX)`` of its
    marker's half-length ``h`` (the same values: ``start + i * ((start + step) - start)``), padded
    with its last value to the longest row; and the (M,) row lengths."""
    n_s = profile_lengths(half_px)
    start = -np.asarray(half_px, dtype=np.float64)
    delta = (start + PROFILE_STEP_PX) - start
    i = np.minimum(np.arange(n_s.max())[None, :], (n_s - 1)[:, None])
    return start[:, None] + i * delta[:, None], n_s


def mid_crossings_all(profiles: np.ndarray, s: Array, n_s: np.ndarray, rows_per_marker: int) -> Array:
    """:func:`mid_crossings` of every marker at once: (R,) offsets [px], NaN where unclear.

    ``profiles`` (R, S) samples (finite: a remap of an image), R = M * ``rows_per_marker``, row ``r``
    of marker ``r // rows_per_marker``, sampled at that marker's offsets ``s`` (M, S) [px] and valid in
    its first ``n_s`` (M,) samples (the rest padding). The sums of a quarter at each end are one matrix
    product with 0/1 masks: the samples of an integer image remapped bilinearly are multiples of 2^-10
    below 2^16, so every sum of them is exact in float64 and equals the reference's in any order.
    """
    prof = np.asarray(profiles, dtype=np.float64)
    n_rows, n_cols = prof.shape
    n_s = np.asarray(n_s)
    rows = np.arange(n_rows)
    marker = rows // rows_per_marker
    q = np.maximum(n_s // 4, 1)  # (M,)
    j = np.arange(n_cols)[None, :]
    ends = np.stack([j < q[:, None], (j >= (n_s - q)[:, None]) & (j < n_s[:, None])], axis=-1)  # (M, S, 2)
    sums = np.matmul(prof.reshape(len(n_s), rows_per_marker, n_cols), ends.astype(np.float64))  # (M, rows, 2)
    q_r = q[marker]
    lo = sums[..., 0].reshape(-1) / q_r
    hi = sums[..., 1].reshape(-1) / q_r
    mid = 0.5 * (lo + hi)
    above = prof >= mid[:, None]  # finite samples: "not above" is "below"
    up = above[:, 1:] > above[:, :-1]  # below, then at or above
    if n_s.min() < n_cols:  # padded rows: no crossing past a row's last sample
        up &= j[:, :-1] < (n_s[marker] - 1)[:, None]
    good = (hi - lo >= MIN_CONTRAST_DN) & (np.count_nonzero(up, axis=1) == 1)
    k = np.argmax(up, axis=1)
    p_k, p_k1 = prof[rows, k], prof[rows, k + 1]
    f = (mid - p_k) / np.where(good, p_k1 - p_k, 1.0)
    s_k, s_k1 = s[marker, k], s[marker, k + 1]
    return np.where(good, s_k + f * (s_k1 - s_k), np.nan)
