"""Seeded generator of calibration joint poses (examples/panda_calib_poses.json comes from here).

Random joint configurations of the Panda are kept when the whole board face
projects inside the camera image with a margin, faces the camera, shows
markers large enough, stays above the table and is not obviously hidden by or
colliding with the arm (capsule checks on the DH skeleton). A greedy
farthest-point pass then picks a set spread in board orientation (about
several axes: parallel rotation axes are degenerate for hand-eye) and image
position. An optional ``accept`` callback (e.g. render + detect) has the last
word on each pick. Re-run with ``python -m exocal.sim.poses``.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import combinations
from pathlib import Path

import numpy as np

from exocal import boards
from exocal.geometry import kinematics, se3
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec, PoseList
from exocal.sim.camera import DEFAULT_CAMERA, SimCamera

#: Sampling box of the joints [rad] (inside the Panda limits).
SAMPLE_LOW = np.array([-0.5, -0.9, -0.9, -2.75, -1.5, 0.6, -2.6])
SAMPLE_HIGH = np.array([1.3, 0.9, 0.9, -1.1, 1.5, 3.2, 2.6])
MAX_VIEW_ANGLE_DEG = 52.0
MIN_MARKER_PX = 36.0
IMAGE_MARGIN_PX = 70.0
LINK_CLEARANCE_M = 0.085


def _seg_dist(p0: Array, p1: Array, q0: Array, q1: Array) -> float:
    """Distance [m] between segments p0-p1 and q0-q1 (sampled, accurate to ~mm)."""
    t = np.linspace(0.0, 1.0, 12)
    a = p0[None] + t[:, None] * (p1 - p0)[None]
    b = q0[None] + t[:, None] * (q1 - q0)[None]
    return float(np.min(np.linalg.norm(a[:, None] - b[None], axis=2)))


def _point_seg_dist(p: Array, a: Array, b: Array) -> float:
    ab = b - a
    t = np.clip(float((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def skeleton(arm: kinematics.DHArm, q: Array) -> list[tuple[Array, Array]]:
    """Link segments (start, end) [m] in the world: base column, links between joint origins, wrist to hand."""
    Ts = arm.link_poses(q)
    pts = [np.zeros(3)] + [T[:3, 3] for T in Ts]
    T_hand_in_world = Ts[-1] @ arm.T_hand_in_last
    segs = [(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
    segs.append((Ts[-1][:3, 3], T_hand_in_world[:3, 3]))
    return [(a, b) for a, b in segs if np.linalg.norm(b - a) > 1e-6]


def board_face_corners(spec: BoardSpec, margin_m: float) -> Array:
    """(4, 3) [m] corners of the marker area grown by ``margin_m``, in the board frame."""
    w, h = boards.extent_m(spec)
    x, y = w / 2 + margin_m, h / 2 + margin_m
    return np.array([[-x, y, 0.0], [x, y, 0.0], [x, -y, 0.0], [-x, -y, 0.0]])


def pose_features(
    arm: kinematics.DHArm, q: Array, cam: SimCamera, T_board_in_hand: Array, spec: BoardSpec
) -> dict[str, object] | None:
    """Board-in-camera geometry of joints ``q`` when all checks pass, else None."""
    T_hand_in_world = arm.T_hand_in_world(q)
    T_board_in_world = T_hand_in_world @ T_board_in_hand
    T_board_in_cam = se3.invert(cam.T_cam_in_world) @ T_board_in_world
    if T_board_in_cam[2, 3] <= 0.3:
        return None
    face = board_face_corners(spec, 0.02)
    world_face = se3.transform_points(T_board_in_world, face)
    if world_face[:, 2].min() < 0.06:
        return None
    pc = se3.transform_points(T_board_in_cam, face)
    uv = pc[:, :2] / pc[:, 2:3] @ cam.K[:2, :2].T + cam.K[:2, 2]
    w, h = cam.image_size
    if uv.min() < IMAGE_MARGIN_PX or uv[:, 0].max() > w - IMAGE_MARGIN_PX or uv[:, 1].max() > h - IMAGE_MARGIN_PX:
        return None
    to_cam = -T_board_in_cam[:3, 3] / np.linalg.norm(T_board_in_cam[:3, 3])
    view_deg = float(np.degrees(np.arccos(np.clip(T_board_in_cam[:3, 2] @ to_cam, -1, 1))))
    if view_deg > MAX_VIEW_ANGLE_DEG:
        return None
    marker = boards.geometry(spec).all_corners.reshape(-1, 4, 3)
    mc = se3.transform_points(T_board_in_cam, marker.reshape(-1, 3))
    muv = (mc[:, :2] / mc[:, 2:3] @ cam.K[:2, :2].T).reshape(-1, 4, 2)
    marker_px = float(np.median(np.linalg.norm(muv - np.roll(muv, -1, axis=1), axis=2)))
    if marker_px < MIN_MARKER_PX:
        return None
    segs = skeleton(arm, q)
    if min(a[2] for a, _ in segs[1:]) < 0.05 or min(b[2] for _, b in segs) < 0.1:
        return None
    for i, j in combinations(range(len(segs)), 2):
        if j - i >= 3 and _seg_dist(*segs[i], *segs[j]) < LINK_CLEARANCE_M:
            return None
    eye = cam.T_cam_in_world[:3, 3]
    probes = np.vstack([world_face, T_board_in_world[:3, 3]])
    for p in probes:
        for a, b in segs[:-2]:  # links up to the wrist: the hand holds the board
            if _point_seg_dist(p, a, b) < LINK_CLEARANCE_M * 0.8:
                return None
            if _seg_dist(eye + 0.02 * (p - eye), p - 0.03 * (p - eye) / np.linalg.norm(p - eye), a, b) < 0.075:
                return None  # the ray to the board passes through a link
    return {"T_board_in_cam": T_board_in_cam, "uv": uv.mean(axis=0), "marker_px": marker_px, "view_deg": view_deg}


def generate_calib_poses(
    rng: np.random.Generator,
    n: int = 20,
    camera: SimCamera = DEFAULT_CAMERA,
    T_board_in_hand: Array | None = None,
    board: BoardSpec | None = None,
    n_candidates: int = 6000,
    accept: Callable[[Array], bool] | None = None,
) -> Array:
    """(n, 7) joint poses [rad] of the Panda for the default (or given) camera and board mount."""
    from exocal.sim.scene import DEFAULT_BOARD, DEFAULT_T_BOARD_IN_HAND

    arm = kinematics.panda()
    spec = board if board is not None else boards.load_board(DEFAULT_BOARD)
    T_board_in_hand_used = DEFAULT_T_BOARD_IN_HAND if T_board_in_hand is None else np.asarray(T_board_in_hand)
    cands: list[tuple[Array, dict[str, object]]] = []
    for _ in range(n_candidates):
        q = rng.uniform(SAMPLE_LOW, SAMPLE_HIGH)
        f = pose_features(arm, q, camera, T_board_in_hand_used, spec)
        if f is not None:
            cands.append((np.round(q, 4), f))
    if len(cands) < n:
        raise ValueError(f"only {len(cands)} of {n_candidates} sampled poses see the board; widen the sampling")
    R = np.array([f["T_board_in_cam"][:3, :3] for _, f in cands])  # type: ignore[index]
    uv = np.array([f["uv"] for _, f in cands])
    big = np.array([f["marker_px"] for _, f in cands], dtype=np.float64)
    mean_R = se3.mean_rotation(R)
    start = int(np.argmin([se3.rotation_angle_rad(mean_R.T @ r) for r in R]))
    chosen: list[int] = []
    rejected: set[int] = set()
    order = [start]
    d_min = np.full(len(cands), np.inf)
    while len(chosen) < n:
        k = order.pop()
        if accept is None or accept(cands[k][0]):
            chosen.append(k)
            rot = np.array([se3.rotation_angle_rad(R[k].T @ r) for r in R]) / np.radians(12.0)
            pos = np.linalg.norm(uv - uv[k], axis=1) / 250.0
            d_min = np.minimum(d_min, np.hypot(rot, pos))
        else:
            rejected.add(k)
        score = d_min * (big / 45.0) ** 0.5
        score[chosen + sorted(rejected)] = -np.inf
        if score.max() == -np.inf:
            raise ValueError(f"found only {len(chosen)} accepted poses of {n}")
        order.append(int(np.argmax(score)))
    return np.array([cands[k][0] for k in chosen])


def pose_list(poses_rad: Array) -> PoseList:
    arm = kinematics.panda()
    return PoseList(format="exocal.poses/1", robot="panda", joint_names=list(arm.joint_names), poses=poses_rad.tolist())


def _detects_whole_board(scene: object) -> Callable[[Array], bool]:
    from exocal.vision import detect

    def accept(q: Array) -> bool:
        img = scene.render(q)  # type: ignore[attr-defined]
        obs, _ = detect.detect_board(img, scene.board)  # type: ignore[attr-defined]
        return obs.n_markers == len(scene.board.ids)  # type: ignore[attr-defined]

    return accept


def main(out: Path = Path("examples/panda_calib_poses.json"), seed: int = 20261212, n: int = 20) -> None:
    from exocal.schema import json_io as io
    from exocal.sim.scene import RobotScene

    with RobotScene() as scene:
        poses = generate_calib_poses(np.random.default_rng(seed), n=n, accept=_detects_whole_board(scene))
    io.save_model(pose_list(poses), out)


if __name__ == "__main__":
    main()
