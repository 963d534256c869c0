"""Fixed-weight blends of the rigid-chain and FK-error fits on the real ABB capture (issue 14, stop 15).

Run: ``python -m bench.bench_blend [--detectors exocal,opencv-charuco,markers]`` (not part of ``make bench``: the
experiment behind :mod:`exocal.handeye.model_blend`, written up in docs/benchmarks.md). For each detection set
and distortion model, two forced solves (``--rigid-robot`` and ``--fk-errors``, K refined, print scale free) are
fitted on each of the benchmark's 4 outer folds (:mod:`bench.realdata`), their parameters blended at a fixed FK
weight ``w`` (:func:`exocal.handeye.model_blend.blend_unknowns`: poses along the geodesic, intrinsics and scale
linearly, and the measured marker size linearly), and the blend scored on the frames the fold left out, exactly
as the benchmark scores every method. ``w`` = 0 and 1 are the two forced models themselves.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench import realdata as rd
from bench.bench_realdata import FORCED, import_capture
from exocal.geometry.projection import K_dist_from_vector, intrinsics_vector
from exocal.handeye.chain import Unknowns
from exocal.handeye.model_blend import blend_unknowns
from exocal.handeye.pipeline import SolveOptions

WEIGHTS = (0.0, 0.25, 0.5, 0.75, 1.0)
FORCED_KW = dict(FORCED)


def blend(a: rd.Fit, b: rd.Fit, w: float) -> rd.Fit:
    """The benchmark's fit ``w`` of the way from ``a`` (rigid) to ``b`` (FK errors)."""
    ua = Unknowns(a.T_A, a.T_C, intrinsics_vector(a.K, a.dist), a.board_scale)
    ub = Unknowns(b.T_A, b.T_C, intrinsics_vector(b.K, b.dist), b.board_scale)
    u = blend_unknowns(ua, ub, w)
    ms = None
    if a.marker_scale is not None or b.marker_scale is not None:
        ms = (1.0 - w) * (a.marker_scale or 1.0) + w * (b.marker_scale or 1.0)
    K, dist = K_dist_from_vector(u.intrinsics)
    return rd.Fit(u.T_cam_in_mount, u.T_board_in_mount, K, dist, u.board_scale, None, None, ms)


def run(capture: Path, detector: str) -> list[tuple[str, float, float]]:
    """(distortion model, FK weight, 4-fold held-out RMS [px]) of every fixed-weight blend."""
    det = rd.load_detections(capture, detector)
    rows = []
    for dist in ("k1k2", "full"):
        rows += [(dist, w, rms) for w, rms in _blends(det, dist)]
    return rows


def _blends(det: rd.Detections, dist: str) -> list[tuple[float, float]]:
    robots = ("--rigid-robot", "--fk-errors")
    names = [f"forced {r} --refine-intrinsics --dist-model {dist} --estimate-board-scale" for r in robots]
    fitters = [rd.exocal_fitter(SolveOptions(**FORCED_KW[n])) for n in names]  # type: ignore[arg-type]
    cache: dict[tuple[tuple[int, ...], int], rd.Fit] = {}

    def get(train: list[int], which: int) -> rd.Fit:
        key = (tuple(train), which)
        if key not in cache:
            cache[key] = fitters[which](det, train)
        return cache[key]

    out = []
    for w in WEIGHTS:
        m = rd.cross_validate(det, lambda d, tr, w=w: blend(get(tr, 0), get(tr, 1), w), f"w={w}")
        out.append((w, m.heldout_rms_px))
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--detectors", default="exocal,opencv-charuco,markers")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="exocal_blend_") as tmp:
        capture = import_capture(Path(tmp) / "capture")
        print(
            "\n## fixed-weight blends of the forced rigid-chain and FK-error fits (K refined, scale free), ABB, 4-fold"
        )
        print("| detections | distortion | " + " | ".join(f"w = {w:g}" for w in WEIGHTS) + " |")
        print("|---|---|" + "---|" * len(WEIGHTS))
        for detector in args.detectors.split(","):
            rows = run(capture, detector)
            for dist in ("k1k2", "full"):
                vals = [r for d, _, r in rows if d == dist]
                print(f"| {detector} | {dist} | " + " | ".join(f"{v:.3f}" for v in vals) + " |", flush=True)


if __name__ == "__main__":
    main()
