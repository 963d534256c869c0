"""edge_profiles: the profile offsets are each marker's own np.arange, and the all-markers mid-level
crossings equal the one-profile-set reference bit for bit (seeded synthetic profiles)."""

from __future__ import annotations

import numpy as np
import pytest

from exocal.vision import edge_profiles
from exocal.vision.edge_profiles import PROFILE_STEP_PX


def test_profile_offsets_are_each_markers_own_arange() -> None:
    half = np.array([1.0, 2.6283, 3.0, 2.6283, 1.37])
    s, n_s = edge_profiles.profile_offsets(half)
    for row, h, n in zip(s, half, n_s, strict=True):
        ref = np.arange(-h, h + 1e-9, PROFILE_STEP_PX)
        assert n == len(ref)
        np.testing.assert_array_equal(row[:n], ref)
        assert np.all(row[n:] == ref[-1])  # padding repeats the last offset (no sample beyond the profile)


def test_profile_lengths_are_numpys_arange_lengths() -> None:
    rng = np.random.default_rng(11)
    # random half-lengths, and ones on the step grid (where the 1e-9 decides the last sample)
    half = np.concatenate([rng.uniform(1.0, 3.0, 2000), np.arange(20, 61) * PROFILE_STEP_PX])
    ref = [len(np.arange(-h, h + 1e-9, PROFILE_STEP_PX)) for h in half.tolist()]
    np.testing.assert_array_equal(edge_profiles.profile_lengths(half), ref)


def _synthetic_profiles(rng: np.random.Generator, half: np.ndarray, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """float32 (M * rows, S) blurred dark -> bright steps on the 2^-10 grid of a remapped uint8 image,
    with low-contrast, double-crossing and flat rows, padded past each marker's length with its last sample."""
    s, n_s = edge_profiles.profile_offsets(half)
    out = np.empty((len(half) * rows, s.shape[1]), dtype=np.float32)
    for m in range(len(half)):
        edge = rng.uniform(-0.6, 0.6, rows)[:, None]
        dark, bright = rng.uniform(10, 80, rows)[:, None], rng.uniform(60, 250, rows)[:, None]
        width = rng.uniform(0.3, 1.2, rows)[:, None]
        prof = dark + (bright - dark) / (1.0 + np.exp(-(s[m][None, :] - edge) / width))
        prof += rng.normal(0.0, 1.0, prof.shape)
        prof[rows // 3] = 128.0  # flat: no contrast
        prof[rows // 2, ::7] = 255.0  # spikes: several crossings
        prof = np.clip(np.rint(prof * 1024.0) / 1024.0, 0.0, 255.0)
        prof[:, n_s[m] :] = prof[:, n_s[m] - 1 : n_s[m]]  # padding: the remap samples the last offset again
        out[m * rows : (m + 1) * rows] = prof
    return out, s


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_all_markers_at_once_equal_the_reference_per_marker(seed: int) -> None:
    rng = np.random.default_rng(seed)
    half = np.concatenate([rng.uniform(1.0, 3.0, 9), [3.0, 1.0]])  # different lengths, one padded to none
    rows = 84
    profiles, s = _synthetic_profiles(rng, half, rows)
    _, n_s = edge_profiles.profile_offsets(half)
    fast = edge_profiles.mid_crossings_all(profiles, s, n_s, rows)
    ref = np.concatenate(
        [
            edge_profiles.mid_crossings(
                profiles[m * rows : (m + 1) * rows, : n_s[m]].astype(np.float64), s[m, : n_s[m]]
            )
            for m in range(len(half))
        ]
    )
    assert np.isfinite(ref).sum() > len(ref) // 3 and np.isnan(ref).any()  # both kinds of rows are tested
    np.testing.assert_array_equal(fast, ref)
    np.testing.assert_array_equal(edge_profiles.mid_crossings_all(profiles.astype(np.float64), s, n_s, rows), ref)
