"""Where the detected marker corners sit against the truth in the sim: edge offsets inside/outside the board.

Run: ``MUJOCO_GL=egl python -m bench.bench_corner_bias [--exact]``. Renders the sim's Panda pose list
(as ``bench_solve``), detects the board under several blur levels (sensor noise of ``bench_solve``'s
default where asked), and compares every corner with the true projection (K, the camera, hand and
board poses of the scene). Each marker edge's offset is the mean displacement of its two corners along
the edge's outward normal [px] (negative: the marker looks smaller). Edges are split into those facing
a neighbouring marker across the board's separation ("inner") and those facing the quiet zone
("outer"), and into markers smaller / larger than the median. ``--exact`` renders the same views with
:class:`exocal.boards.render.BoardRenderer` (area-integrated print, no texture mip-mapping) instead of
MuJoCo, which separates the detector's part from the renderer's.
"""

from __future__ import annotations

import argparse

import numpy as np

from exocal import boards
from exocal.geometry.se3 import Array
from exocal.schema import BoardSpec
from exocal.sim.noise import add_sensor_noise
from exocal.vision import detect

#: (label, sensor noise [DN], blur sigma [px]); the second row is bench_solve's default scene.
LEVELS = [("clean", 0.0, 0.0), ("2 DN + 0.5 px blur", 2.0, 0.5), ("1.0 px blur", 0.0, 1.0), ("1.5 px blur", 0.0, 1.5)]


def true_corners_px(board: BoardSpec, ids: np.ndarray, T_board_in_cam: Array, K: Array) -> Array:
    """(4 N, 2) [px] pinhole projection of the markers ``ids``' corners (no distortion: the sim's camera)."""
    X = boards.geometry(board).object_points(ids) @ T_board_in_cam[:3, :3].T + T_board_in_cam[:3, 3]
    return (X[:, :2] / X[:, 2:]) @ K[:2, :2].T + K[:2, 2]


def edge_offsets_px(detected_px: Array, true_px: Array) -> tuple[Array, Array]:
    """(M, 4) outward offset [px] of each marker edge (corner i to i + 1) and (M,) marker side [px]."""
    det, tru = detected_px.reshape(-1, 4, 2), true_px.reshape(-1, 4, 2)
    a, b = tru, np.roll(tru, -1, axis=1)
    d = (b - a) / np.linalg.norm(b - a, axis=2)[..., None]
    n = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    n[np.sum(n * ((a + b) / 2 - tru.mean(axis=1, keepdims=True)), axis=2) < 0] *= -1.0
    e = det - tru
    off = 0.5 * (np.sum(e * n, axis=2) + np.sum(np.roll(e, -1, axis=1) * n, axis=2))
    return off, np.linalg.norm(b - a, axis=2).mean(axis=1)


def facing_neighbour(board: BoardSpec, ids: np.ndarray) -> np.ndarray:
    """(M, 4) bool: the edge faces another marker of the board across the separation (not the quiet zone)."""
    geo = boards.geometry(board)
    quads = geo.object_points(ids).reshape(-1, 4, 3)[..., :2]
    centres = geo.object_points(np.asarray(board.ids)).reshape(-1, 4, 3)[..., :2].mean(axis=1)
    mid = 0.5 * (quads + np.roll(quads, -1, axis=1))
    c = quads.mean(axis=1, keepdims=True)
    sep = (board.marker_separation_m or 0.0) / board.marker_length_m
    probe = c + 2.0 * (1.0 + sep) * (mid - c)  # the centre of the next marker in that direction
    dist = np.linalg.norm(probe[:, :, None, :] - centres[None, None], axis=3).min(axis=2)
    return dist < 0.3 * board.marker_length_m


def exact_views(board: BoardSpec, T_board_in_cam: list[Array], K: Array, size: tuple[int, int]) -> list[np.ndarray]:
    """The same views rendered by BoardRenderer (print 20..220 DN on a 128 DN background), (H, W, 3) uint8."""
    from exocal.boards.render import BoardRenderer

    w, h = size
    out = []
    for T in T_board_in_cam:
        x = true_corners_px(board, np.asarray(board.ids), T, K)
        lo = np.maximum(np.floor(x.min(axis=0) - 25).astype(int), 0)
        hi = np.minimum(np.ceil(x.max(axis=0) + 25).astype(int), [w, h])
        r = BoardRenderer(board, (int(lo[0]), int(lo[1])), (int(hi[1] - lo[1]), int(hi[0] - lo[0])), K, np.zeros(5))
        img = np.full((h, w), 128.0)
        img[lo[1] : hi[1], lo[0] : hi[0]] = 20.0 + 200.0 * r.render(T)
        out.append(np.repeat(np.clip(np.rint(img), 0, 255).astype(np.uint8)[..., None], 3, axis=2))
    return out


def measure(imgs: list[np.ndarray], T_board_in_cam: list[Array], K: Array, board: BoardSpec, sigma_dn: float,
            blur: float, seed: int = 0) -> dict[str, float]:  # fmt: skip
    """Mean edge offsets [px] (inner / outer, small / large markers) and the corner RMS [px] over the frames."""
    rng = np.random.default_rng(seed)
    offs, inner, sides, errs = [], [], [], []
    for img, T in zip(imgs, T_board_in_cam, strict=True):
        noisy = add_sensor_noise(img, rng, sigma_dn, blur) if (sigma_dn or blur) else img
        obs, _ = detect.detect_board(noisy, board)
        if not obs.n_corners:
            continue
        truth = true_corners_px(board, obs.ids, T, K)
        off, side = edge_offsets_px(obs.image_points_px, truth)
        offs.append(off)
        inner.append(facing_neighbour(board, obs.ids))
        sides.append(np.repeat(side[:, None], 4, axis=1))
        errs.append(obs.image_points_px - truth)
    off, inn, side = np.concatenate(offs).ravel(), np.concatenate(inner).ravel(), np.concatenate(sides).ravel()
    small = side < np.median(side)
    e = np.concatenate(errs)
    return {
        "inner": float(off[inn].mean()),
        "outer": float(off[~inn].mean()),
        "inner_small": float(off[inn & small].mean()),
        "inner_large": float(off[inn & ~small].mean()),
        "corner_rms": float(np.sqrt((e**2).sum(axis=1).mean())),
        "side_min": float(side.min()),
        "side_max": float(side.max()),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--exact", action="store_true", help="BoardRenderer views instead of MuJoCo's")
    args = ap.parse_args()
    from bench.bench_solve import _clean_renders

    imgs, Th, truth, board = _clean_renders()
    T_cam_in_world, T_board_in_hand, K = truth
    T_bc = [np.linalg.inv(T_cam_in_world) @ T @ T_board_in_hand for T in Th]
    if args.exact:
        imgs = exact_views(board, T_bc, K, (1920, 1080))
    src = "BoardRenderer (exact area integration)" if args.exact else "MuJoCo"
    print(f"\n## marker edge offsets vs truth, {src}, {len(imgs)} views of '{board.name}' [px, + outward]")
    print("| scene | inner edges | outer edges | inner, small markers | inner, large markers | corner RMS |")
    print("|---|---|---|---|---|---|")
    for label, sigma_dn, blur in LEVELS:
        m = measure(imgs, T_bc, K, board, sigma_dn, blur)
        print(
            f"| {label} | {m['inner']:+.4f} | {m['outer']:+.4f} | {m['inner_small']:+.4f} | {m['inner_large']:+.4f} "
            f"| {m['corner_rms']:.4f} |"
        )
    print(f"(markers {m['side_min']:.0f}-{m['side_max']:.0f} px)")


if __name__ == "__main__":
    main()
