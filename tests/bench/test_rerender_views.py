"""bench/rerender_views.py: seeded jittered pose sets, redrawing refused views, cache keys, corners vs truth."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))  # the benchmark lives in bench/, beside the package

from bench import rerender_views as rv  # noqa: E402
from exocal.geometry import se3  # noqa: E402
from exocal.geometry.kinematics import panda  # noqa: E402
from exocal.sim.camera import DEFAULT_CAMERA  # noqa: E402
from exocal.sim.scene import DEFAULT_T_BOARD_IN_HAND  # noqa: E402
from exocal.vision import pnp  # noqa: E402


def test_pose_sets_are_seeded_jittered_and_within_the_limits() -> None:
    q0 = np.zeros((5, 3))
    lower, upper = np.full(3, -0.05), np.full(3, 0.05)
    a = rv.pose_sets(np.random.default_rng(1), q0, 4, 0.03, lower, upper)
    b = rv.pose_sets(np.random.default_rng(1), q0, 4, 0.03, lower, upper)
    assert a.shape == (4, 5, 3)
    assert np.array_equal(a, b)
    assert np.all(a >= lower + 1e-3 - 1e-12) and np.all(a <= upper - 1e-3 + 1e-12)
    assert not np.allclose(a[0], a[1])  # every set is a new draw
    inner = a[np.abs(a) < 0.049]
    assert 0.01 < inner.std() < 0.04  # the jitter's size (clipped tails removed)


def test_cache_keys_differ_by_pose_and_scene() -> None:
    q = np.zeros((2, 7))
    assert rv._key(q, "a") == rv._key(q.copy(), "a")
    assert rv._key(q, "a") != rv._key(q, "b")
    q2 = q.copy()
    q2[1, 3] = 1e-9
    assert rv._key(q, "a") != rv._key(q2, "a")


def test_refused_views_are_jittered_again_until_accepted() -> None:
    q0 = np.zeros((6, 2))
    lower, upper = np.full(2, -1.0), np.full(2, 1.0)
    rng = np.random.default_rng(3)
    sets = rv.pose_sets(rng, q0, 3, 0.1, lower, upper)

    def accept(q: np.ndarray) -> bool:
        return bool(q[0] > 0.0)  # refuses about half of the draws

    out, redrawn = rv.redraw_rejected(rng, sets, q0, 0.1, lower, upper, accept)
    assert out.shape == sets.shape
    assert all(accept(q) for q in out.reshape(-1, 2))
    kept = sets[..., 0] > 0.0
    assert np.array_equal(out[kept], sets[kept])  # accepted views are untouched
    assert redrawn == int((~kept).sum()) > 0


def test_a_view_no_draw_can_fix_raises() -> None:
    q0 = np.zeros((1, 2))
    sets = rv.pose_sets(np.random.default_rng(0), q0, 1, 0.1, np.full(2, -1.0), np.full(2, 1.0))
    try:
        rv.redraw_rejected(np.random.default_rng(0), sets, q0, 0.1, np.full(2, -1.0), np.full(2, 1.0),
                           lambda q: False, max_tries=5)  # fmt: skip
    except RuntimeError as e:
        assert "view 0" in str(e) and "5 draws" in str(e)
    else:
        raise AssertionError("expected a RuntimeError")


def test_the_shipped_poses_pass_the_generators_checks() -> None:
    from bench.bench_solve import _POSES_Q

    accept = rv.accept_as_generator()
    assert all(accept(q) for q in _POSES_Q)


def test_corner_errors_are_the_distance_from_the_true_projection() -> None:
    from bench.bench_solve import _POSES_Q

    q = _POSES_Q[:2]
    T = se3.invert(DEFAULT_CAMERA.T_cam_in_world) @ panda().T_hand_in_world(q[0]) @ DEFAULT_T_BOARD_IN_HAND
    X = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0]])
    uv = pnp.project(X, T, DEFAULT_CAMERA.K, np.zeros(5))
    shifted = uv + np.array([[0.0, 0.0], [0.6, 0.8], [0.0, 0.3]])  # worst corner 1 px off
    obs = [SimpleNamespace(object_points_m=X, image_points_px=shifted), None]
    worst = rv.corner_errors_px(obs, q)
    assert np.isclose(worst[0], 1.0) and np.isnan(worst[1])
