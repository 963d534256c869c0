"""The smooth-FK-error draws of ``bench_solve --only offsets`` scored on fresh poses instead of 4 folds.

Each model is fitted on all 20 rendered frames of a draw and predicts ``M`` poses it never saw: joint vectors
near the calibration poses (each joint moved by N(0, 0.15 rad)) where the board is in view and faces the camera,
observed as the true projection of the board's corners (true K, true board mount, the arm at the true joints)
plus Gaussian noise of the detections' own size (their RMS against the truth in the exact-FK renders), and
predicted through the rigid chain from the recorded joints (true + the draw's common offsets + N(0, 3e-5 rad)).
The scorer has no fold noise, and its poses are not the calibration poses: which forced model is best can differ
from the 4-fold benchmark's.

Run: ``MUJOCO_GL=egl python -m bench.bench_solve --only fresh [--draws N]``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from exocal.geometry import se3
from exocal.geometry.kinematics import panda
from exocal.geometry.se3 import Array
from exocal.handeye.marker_scale import printed_points
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import pnp

#: Fresh poses per draw, the joint spread around the calibration poses [rad], the image margin [px].
M_POSES, SPREAD_RAD, MARGIN_PX = 200, 0.15, 5.0
#: A fresh pose keeps at least this share of the board's corners in the image, and the board faces the camera
#: by at least this cosine.
MIN_INSIDE, MIN_FACING = 0.8, 0.3


def _observe(obj_m: Array, q: Array, truth: tuple[Array, Array, Array]) -> tuple[Array, Array]:
    """(N, 2) [px] true projection of the board points at true joints ``q``, and the board pose in the camera."""
    T_cam_in_world, T_board_in_hand, K = truth
    T_board_in_cam = se3.invert(T_cam_in_world) @ panda().T_hand_in_world(q) @ T_board_in_hand
    return pnp.project(obj_m, T_board_in_cam, K, np.zeros(5)), T_board_in_cam


def detection_sigma_px(obs: Sequence[Any], q_true: Sequence[Array], truth: tuple[Array, Array, Array]) -> float:
    """RMS per coordinate [px] of the detections against the true projection (exact FK)."""
    res = [
        o.image_points_px - _observe(o.object_points_m, q, truth)[0]
        for o, q in zip(obs, q_true, strict=True)
        if o is not None
    ]
    return float(np.sqrt(np.mean(np.concatenate(res) ** 2)))


def fresh_poses(
    rng: np.random.Generator,
    q_calib: Array,
    offsets_rad: Array,
    obj_m: Array,
    truth: tuple[Array, Array, Array],
    sigma_px: float,
    size: tuple[int, int],
    joint_noise_rad: float = 3e-5,
) -> list[tuple[Array, Array, Array]]:
    """``M_POSES`` test poses: (board points (N, 3) [m], observed (N, 2) [px], recorded T_hand_in_world (4, 4))."""
    w, h = size
    out: list[tuple[Array, Array, Array]] = []
    while len(out) < M_POSES:
        q = q_calib[rng.integers(len(q_calib))] + rng.normal(0, SPREAD_RAD, q_calib.shape[1])
        uv, T = _observe(obj_m, q, truth)
        inside = (
            (uv[:, 0] > MARGIN_PX) & (uv[:, 0] < w - MARGIN_PX) & (uv[:, 1] > MARGIN_PX) & (uv[:, 1] < h - MARGIN_PX)
        )
        facing = -float(T[:3, 2] @ T[:3, 3]) / float(np.linalg.norm(T[:3, 3]))
        if inside.mean() < MIN_INSIDE or facing < MIN_FACING:
            continue
        seen = uv[inside] + rng.normal(0, sigma_px, (int(inside.sum()), 2))
        q_rec = q + offsets_rad + rng.normal(0, joint_noise_rad, len(q))
        out.append((obj_m[inside], seen, panda().T_hand_in_world(q_rec)))
    return out


def score_px(out: Any, tests: Sequence[tuple[Array, Array, Array]], board_kind: str) -> float:
    """RMS [px] of the fresh poses' corners predicted through the solve's rigid chain."""
    res = []
    for obj, uv, T_hand_in_world in tests:
        X = printed_points(obj, board_kind, out.marker_scale, out.board_scale)
        T_board_in_cam = se3.invert(out.T_cam_in_mount) @ T_hand_in_world @ out.T_board_in_mount
        res.append(uv - pnp.project(X, T_board_in_cam, out.K, out.dist))
    r = np.concatenate(res)
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))


def fresh_draw(
    obs: Sequence[Any],
    q_rec: Sequence[Array],
    offsets_rad: Array,
    q_calib: Array,
    truth: tuple[Array, Array, Array],
    board_kind: str,
    models: Sequence[tuple[str, SolveOptions]],
    sigma_px: float,
    seed: int,
    size: tuple[int, int] = (1920, 1080),
) -> dict[str, float]:
    """{model label: fresh-pose RMS [px]} of one draw, each model fitted on every frame of it."""
    arm = panda()
    template = max((o for o in obs if o is not None), key=lambda o: o.n_corners).object_points_m
    tests = fresh_poses(np.random.default_rng(10_000 + seed), q_calib, offsets_rad, template, truth, sigma_px, size)
    B = [arm.T_hand_in_world(q) for q in q_rec]
    scores = {}
    for label, opts in models:
        o = dataclasses.replace(opts, mode="eye_to_hand", use_frames=[i for i, x in enumerate(obs) if x is not None])
        out = solve_chain(list(obs), B, size, o, joint_positions=list(q_rec), robot=arm)
        scores[label] = score_px(out, tests, board_kind)
    return scores
