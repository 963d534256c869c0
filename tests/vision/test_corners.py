"""corners: straight-edge corner refinement on homography-rendered boards (exact truth) with sensor noise."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import synth

from exocal import boards
from exocal.geometry import se3
from exocal.vision import corners, detect, edge_profiles, pnp

SENSOR_NOISE_DN = 2.0
EDGE_MEDIAN_TOL_PX = 0.1  # edge fits: measured ~0.02 px on ~90 px markers
SUBPIX_RATIO = 3.0  # cornerSubPix is pulled into the marker: measured ~0.1-0.2 px here
CELLS = 8  # DICT_6X6 marker side in bits incl. the border
#: A detector start this far off [px] (OpenCV's contour corners at oblique views: 1-2.9 px measured on the
#: re-rendered Panda sets) must still be refined; every refined corner within FAR_START_TOL_PX of the truth.
FAR_START_PX = 2.5
FAR_START_TOL_PX = 0.1  # measured 0.03-0.05 px (the detector path, 4 noise seeds) on the oblique view
#: The oblique view: even-larger-4x4 at 0.91 m, tilted 49 deg, ~42 px markers, 0.5 px lens blur.
OBLIQUE_RPY_XYZ = (3.512, 0.7692, -0.4942, -0.0238, -0.0079, 0.9094)


@pytest.fixture(scope="module")
def view() -> tuple[np.ndarray, np.ndarray, object]:
    """(noisy BGR image, T_board_in_cam, spec): even-larger-4x4 at 0.5 m, tilted ~25 deg, ~90 px markers."""
    spec = boards.load_board("even-larger-4x4")
    T = se3.make_T(se3.rpy_to_R([np.pi + 0.35, 0.25, 0.3]), [0.03, -0.02, 0.5])
    img = synth.board_image_in_camera(spec, T, synth.K_TRUE)
    rng = np.random.default_rng(0)
    noisy = np.clip(img + rng.normal(0, SENSOR_NOISE_DN, img.shape), 0, 255).astype(np.uint8)
    return noisy, T, spec


def _errors(obs: detect.BoardObservation, T: np.ndarray) -> np.ndarray:
    truth = pnp.project(obs.object_points_m, T, synth.K_TRUE, np.zeros(5))
    return np.linalg.norm(obs.image_points_px - truth, axis=1)


def test_edge_refinement_beats_subpix(view: tuple) -> None:
    img, T, spec = view
    edge, _ = detect.detect_board(img, spec, corner_refine="edge")
    sub, _ = detect.detect_board(img, spec, corner_refine="subpix")
    assert edge.n_corners == sub.n_corners == 4 * len(spec.ids)
    assert edge.marker_px is not None and 60 < edge.marker_px < 130
    e_edge, e_sub = np.median(_errors(edge, T)), np.median(_errors(sub, T))
    print(f"median corner error: edge {e_edge:.3f} px, subpix {e_sub:.3f} px")
    assert e_edge < EDGE_MEDIAN_TOL_PX, f"edge median {e_edge:.3f} px"
    assert e_sub > SUBPIX_RATIO * e_edge, f"subpix {e_sub:.3f} px vs edge {e_edge:.3f} px"
    assert np.percentile(_errors(edge, T), 95) < 2 * EDGE_MEDIAN_TOL_PX


def test_refine_corners_directly(view: tuple) -> None:
    img, T, spec = view
    sub, _ = detect.detect_board(img, spec, corner_refine="subpix")
    gray = detect.to_gray(img)
    gap = spec.marker_separation_m / spec.marker_length_m
    out, ok = corners.refine_corners(gray, sub.image_points_px.reshape(-1, 4, 2), CELLS, gap)
    assert out.shape == (len(spec.ids), 4, 2) and ok.all()
    refined = detect.BoardObservation(spec, sub.ids, sub.object_points_m, out.reshape(-1, 2))
    assert np.median(_errors(refined, T)) < EDGE_MEDIAN_TOL_PX


def test_unclear_edge_keeps_input_corners(view: tuple) -> None:
    img, _, spec = view
    sub, _ = detect.detect_board(img, spec, corner_refine="subpix")
    c_in = sub.image_points_px.reshape(-1, 4, 2)
    gray = detect.to_gray(img).copy()
    # paint the white outside one edge (top-left -> top-right) of the first marker dark: no edge to fit there
    a, b = c_in[0, 0], c_in[0, 1]
    centre = c_in[0].mean(axis=0)
    n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
    if n @ ((a + b) / 2 - centre) < 0:
        n = -n
    quad = np.array([a - 0.2 * (b - a), b + 0.2 * (b - a), b + 0.2 * (b - a) + 12 * n, a - 0.2 * (b - a) + 12 * n])
    cv2.fillConvexPoly(gray, np.round(quad).astype(np.int32), 0)
    gap = spec.marker_separation_m / spec.marker_length_m
    out, ok = corners.refine_corners(gray, c_in, CELLS, gap)
    assert not ok[0]
    np.testing.assert_array_equal(out[0], c_in[0])  # unchanged, bit for bit
    assert ok[1:].sum() >= len(ok) - 3  # neighbours whose gap was painted may drop too; the rest refine
    assert corners.refine_marker(gray, c_in[0]) is None


def _scattered(rng: np.random.Generator, n: int, length_px: float) -> np.ndarray:
    """(n, 2) offsets of ``length_px`` [px] in random directions."""
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    return length_px * np.column_stack([np.cos(a), np.sin(a)])


def test_start_far_off_is_refined_not_kept(view: tuple) -> None:
    """A marker whose start corners are FAR_START_PX off in scattered directions (the first edge-line pass
    moves > EDGE_MAX_SHIFT_PX, so it is redone from its own corners) is refined to the truth, not refused."""
    img, T, spec = view
    gray = detect.to_gray(img)
    ids = np.asarray(spec.ids)
    truth = pnp.project(boards.geometry(spec).object_points(ids), T, synth.K_TRUE, np.zeros(5)).reshape(-1, 4, 2)
    rng = np.random.default_rng(3)
    start = truth + _scattered(rng, truth.size // 2, 0.3).reshape(truth.shape)  # detector-like start
    start[5] = truth[5] + _scattered(rng, 4, FAR_START_PX)
    lines, ok1 = corners.refine_edge_lines(gray, start, CELLS, 0.1)
    assert ok1.all()
    assert np.max(np.linalg.norm(lines[5] - start[5], axis=1)) > corners.EDGE_MAX_SHIFT_PX  # the redo's case
    out, ok = corners.refine_corners(gray, start, CELLS, 0.1)
    assert ok.all()
    err = np.linalg.norm(out - truth, axis=2)
    assert err.max() < FAR_START_TOL_PX, err.max(axis=1)


@pytest.mark.parametrize("seed", [0, 2])
def test_oblique_view_has_no_marker_off_the_truth(seed: int) -> None:
    """detect_board on a 49 deg view whose OpenCV corners are ~2 px off for some markers (before the first
    stage's redo those markers kept them: 1.7-2.2 px off): every corner within FAR_START_TOL_PX."""
    spec = boards.load_board("even-larger-4x4")
    T = se3.make_T(se3.rpy_to_R(OBLIQUE_RPY_XYZ[:3]), OBLIQUE_RPY_XYZ[3:])
    img = synth.board_image_in_camera(spec, T, synth.K_TRUE, lens_blur_px=0.5)
    noisy = np.clip(img + np.random.default_rng(seed).normal(0, SENSOR_NOISE_DN, img.shape), 0, 255).astype(np.uint8)
    obs, _ = detect.detect_board(noisy, spec)
    sub, _ = detect.detect_board(noisy, spec, corner_refine="subpix")
    assert len(obs.ids) == len(sub.ids) == len(spec.ids)
    assert _errors(sub, T).max() > corners.EDGE_MAX_SHIFT_PX - 0.5  # the detector's start is far off somewhere
    assert _errors(obs, T).max() < FAR_START_TOL_PX


def test_profile_half_length_limits() -> None:
    # a fraction of the smaller of border cell and gap, clipped to [MIN_HALF_PX, MAX_HALF_PX]
    f = corners.HALF_FRACTION
    marker = 25.0  # [px]: cell 3.125 px, gap 2.5 px -> the gap decides
    assert corners.profile_half_px(marker, 8, 0.1) == pytest.approx(f * 0.1 * marker)
    assert corners.MIN_HALF_PX < f * 0.1 * marker < corners.MAX_HALF_PX
    assert corners.profile_half_px(marker, 8, None) == pytest.approx(min(f * marker / 8, corners.MAX_HALF_PX))
    assert corners.profile_half_px(1000.0, 8, 0.1) == corners.MAX_HALF_PX
    assert corners.profile_half_px(5.0, 8, 0.1) == corners.MIN_HALF_PX


def test_all_markers_at_once_equal_one_at_a_time(view: tuple) -> None:
    """refine_edge_lines (every marker in one remap) gives refine_marker's corners for each marker."""
    img, _, _ = view
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    det = detect.detect_markers(img, "DICT_6X6_250", corner_refine="subpix")
    rng = np.random.default_rng(4)
    start = det.corners_px + rng.normal(0, 0.3, det.corners_px.shape)  # detector-like start, off by ~0.3 px
    start[0, 1] += 6.0  # one marker pushed off its edges: refused by both
    start[3] += _scattered(rng, 4, FAR_START_PX)  # far off: both redo the first pass from its own corners
    start = np.concatenate([start, start[1:2] * 0.5 + 400.0])  # a smaller copy of a marker, on the grey background
    out, ok = corners.refine_edge_lines(gray, start, CELLS, 0.25)
    assert not ok[0] and ok[1:-1].all()
    assert np.max(np.linalg.norm(out[3] - start[3], axis=1)) > corners.EDGE_MAX_SHIFT_PX
    for m in range(len(start)):
        side = float(np.mean(np.linalg.norm(start[m] - np.roll(start[m], -1, axis=0), axis=1)))
        ref = corners.refine_marker(gray, start[m], corners.profile_half_px(side, CELLS, 0.25))
        if ref is None:
            assert not ok[m] and np.array_equal(out[m], start[m])
        else:
            assert ok[m]
            np.testing.assert_allclose(out[m], ref, atol=1e-9)


def test_profile_half_all_is_profile_half_px_of_each_marker() -> None:
    side = np.concatenate([np.random.default_rng(8).uniform(3.0, 400.0, 500), [8.0, 30.0, 1000.0]])
    for gap in (None, 0.1, 0.25):
        ref = [corners.profile_half_px(float(x), CELLS, gap) for x in side]
        np.testing.assert_array_equal(corners.profile_half_all(side, CELLS, gap), ref)


def _reference_edge_lines(img: np.ndarray, c: np.ndarray, half_px: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """corners._edge_lines written straightforwardly: float64 maps rounded by astype, np.roll for the
    neighbouring edges, each marker's own np.arange offsets and mid_crossings marker by marker."""
    m, n_p = len(c), corners.N_PROFILES
    offsets = [np.arange(-h, h + 1e-9, edge_profiles.PROFILE_STEP_PX) for h in half_px.tolist()]
    width = max(len(o) for o in offsets)
    s = np.array([np.concatenate([o, np.full(width - len(o), o[-1])]) for o in offsets])
    t = np.linspace(corners.CORNER_SKIP, 1.0 - corners.CORNER_SKIP, n_p)
    a, b = c, np.roll(c, -1, axis=1)
    length = np.linalg.norm(b - a, axis=2)
    good_len = np.all(length > 1e-9, axis=1)
    d = (b - a) / np.maximum(length, 1e-9)[..., None]
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    flip = np.sum(n * (0.5 * (a + b) - c.mean(axis=1, keepdims=True)), axis=2) < 0
    n[flip] *= -1.0
    p0 = a[:, :, None, :] + t[None, None, :, None] * (b - a)[:, :, None, :]
    ss = s[:, None, None, :]
    map_x = (p0[..., 0, None] + ss * n[:, :, None, None, 0]).astype(np.float32).reshape(-1, width)
    map_y = (p0[..., 1, None] + ss * n[:, :, None, None, 1]).astype(np.float32).reshape(-1, width)
    prof = cv2.remap(img.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR).astype(np.float64)
    rows = 4 * n_p
    off = np.concatenate(
        [edge_profiles.mid_crossings(prof[k * rows : (k + 1) * rows, : len(o)], o) for k, o in enumerate(offsets)]
    ).reshape(m, 4, n_p)
    valid = np.isfinite(off)
    ok = good_len & np.all(valid.sum(axis=2) >= n_p // 2, axis=1)
    e = p0 + np.where(valid, off, 0.0)[..., None] * n[:, :, None, :]
    w = valid.astype(np.float64)
    mu = (e * w[..., None]).sum(axis=2) / np.maximum(w.sum(axis=2), 1.0)[..., None]
    r = (e - mu[:, :, None, :]) * w[..., None]
    normal = np.linalg.eigh(np.einsum("mkpj,mkpl->mkjl", r, r))[1][..., :, 0]
    rhs = np.sum(normal * mu, axis=2)
    A = np.stack([np.roll(normal, 1, axis=1), normal], axis=2)
    B = np.stack([np.roll(rhs, 1, axis=1), rhs], axis=2)
    singular = np.abs(np.linalg.det(A)) < 1e-12
    ok &= ~np.any(singular, axis=1)
    A[singular] = np.eye(2)
    out = np.linalg.solve(A, B[..., None])[..., 0]
    return np.where(ok[:, None, None], out, c), ok


def _reference_fit_edges(img: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """corners._fit_edges written straightforwardly (float64 maps rounded by astype, np.roll, float64 extremes)."""
    m, n_t = len(quads), corners.GRADIENT_SAMPLES
    a, b = quads, np.roll(quads, -1, axis=1)
    vec = b - a
    length = np.linalg.norm(vec, axis=2)
    ok = np.all(length >= 4.0, axis=1)
    d = vec / np.maximum(length, 1e-9)[..., None]
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    flip = np.sum(n * ((a + b) / 2.0 - quads.mean(axis=1, keepdims=True)), axis=2) < 0
    n[flip] *= -1.0
    s = np.linspace(-corners.GRADIENT_HALF_PX, corners.GRADIENT_HALF_PX, 17)
    s_mid = (s[:-1] + s[1:]) / 2.0
    base = a[:, :, None, :] + np.linspace(0.12, 0.88, n_t)[None, None, :, None] * vec[:, :, None, :]
    map_x = (base[..., 0, None] + s * n[:, :, None, None, 0]).astype(np.float32).reshape(-1, len(s))
    map_y = (base[..., 1, None] + s * n[:, :, None, None, 1]).astype(np.float32).reshape(-1, len(s))
    prof = cv2.remap(img.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR).astype(np.float64)
    prof = prof.reshape(m, 4, n_t, len(s))
    grad = np.clip(np.diff(prof, axis=3), 0.0, None)
    w = grad.sum(axis=3)
    good = (w > 1e-6) & (prof.max(axis=3) - prof.min(axis=3) > 20.0)
    ok &= np.all(good.sum(axis=2) >= n_t // 2, axis=1)
    e = base + ((grad * s_mid).sum(axis=3) / np.maximum(w, 1e-9))[..., None] * n[:, :, None, :]
    wt = good.astype(np.float64)
    mu = (e * wt[..., None]).sum(axis=2) / np.maximum(wt.sum(axis=2), 1.0)[..., None]
    r = (e - mu[:, :, None, :]) * wt[..., None]
    direction = np.linalg.eigh(np.einsum("mktj,mktl->mkjl", r, r))[1][..., :, 1]
    p1, d1 = np.roll(mu, 1, axis=1), np.roll(direction, 1, axis=1)
    A = np.stack([d1, -direction], axis=-1)
    det = np.linalg.det(A)
    ok &= np.all(np.abs(det) > 1e-6, axis=1)
    A[np.abs(det) <= 1e-6] = np.eye(2)
    k = np.linalg.solve(A, (mu - p1)[..., None])[..., 0]
    return p1 + k[..., :1] * d1, ok


@pytest.mark.parametrize("seed", [0, 1])
def test_edge_fits_equal_their_straightforward_form(view: tuple, seed: int) -> None:
    """Both stages bit for bit against the reference forms, on detector-like starts, a pushed-off marker,
    a small copy on the background, a degenerate quad and one past the frame's edge."""
    img, _, _ = view
    gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    det = detect.detect_markers(img, "DICT_6X6_250", corner_refine="subpix")
    rng = np.random.default_rng(seed)
    start = det.corners_px + rng.normal(0, 0.3, det.corners_px.shape)
    start[0, 1] += 6.0
    tiny = np.full((1, 4, 2), 300.0) + rng.normal(0, 1.0, (1, 4, 2))  # edges shorter than 4 px
    outside = start[2:3] + np.array([gray.shape[1] - start[2, :, 0].min() - 20.0, 0.0])  # partly off the frame
    start = np.concatenate([start, start[1:2] * 0.5 + 400.0, tiny, outside])
    side = np.mean(np.linalg.norm(start - np.roll(start, -1, axis=1), axis=2), axis=1)
    half = corners.profile_half_all(side, CELLS, 0.25)
    lines, ok = corners._edge_lines(gray, start, half)
    ref_lines, ref_ok = _reference_edge_lines(gray, start, half)
    np.testing.assert_array_equal(ok, ref_ok)
    np.testing.assert_array_equal(lines, ref_lines)
    assert ok.sum() >= len(start) - 4
    quads = np.where(ok[:, None, None], lines, start)
    fit, fit_ok = corners._fit_edges(gray, quads)
    ref_fit, ref_fit_ok = _reference_fit_edges(gray, quads)
    np.testing.assert_array_equal(fit_ok, ref_fit_ok)
    np.testing.assert_array_equal(fit, ref_fit)
    assert fit_ok.sum() >= len(start) - 4 and not fit_ok[-2]
