"""Real-data benchmark: industrial_calibration's ABB ChArUco capture, imported and cross-validated.

Run: ``python -m bench.bench_realdata`` (part of ``make bench``). Needs ``<repo>/../shared/realdata``
(skipped with a message where it is absent). Steps: ``exocal import industrial-calibration`` into a
temp folder, ``exocal solve`` with default options (its in-sample RMS, as a user sees it), then
:mod:`bench.realdata`'s 4-fold cross-validation of exocal's default solve, a rigid-chain fit with the
given K and OpenCV's closed forms, all on the same detections, for each detector available.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from bench import realdata_baselines as baselines
from bench.realdata import ABB, DETECTORS, K_FOLDS, Detections, Metrics, cross_validate, exocal_fitter, load_detections
from exocal.handeye.closed_form import ALL_METHODS
from exocal.handeye.pipeline import SolveOptions
from exocal.vision import pnp

#: exocal solve with flags: `--rigid-robot`, `--rigid-robot --refine-intrinsics`.
VARIANTS = [
    ("exocal --rigid-robot", {"model_fk_errors": False}),
    ("exocal --rigid-robot --refine-intrinsics", {"model_fk_errors": False, "fix_intrinsics": False}),
]
#: Every single model the default chooses among, forced by flags (robot x intrinsics x print scale).
FORCED = [
    (
        f"forced {'--fk-errors' if fk else '--rigid-robot'} "
        + ("--fix-intrinsics" if intr == "given" else f"--refine-intrinsics --dist-model {intr}")
        + (" --estimate-board-scale" if free else " --assume-exact-board"),
        {
            "model_fk_errors": fk,
            "fix_intrinsics": intr == "given",
            "dist_model": None if intr == "given" else intr,
            "estimate_board_scale": free,
            "assume_exact_board": not free,
        },
    )
    for fk in (False, True)
    for intr in ("given", "k1k2", "full")
    for free in (True, False)
]
#: The issue-13 targets for exocal's defaults, and industrial_calibration's own test bars (in-sample).
TARGETS = {"in_sample_rms_px": 1.0, "heldout_rms_px": 1.5, "heldout_centre_mm": 3.0}
IC_BARS = {"in_sample_rms_px": 1.5, "in_sample_pnp_pos_mm": 6.0, "in_sample_pnp_rot_deg": 1.5}


def import_capture(out: Path) -> Path:
    """``exocal import industrial-calibration`` (through the CLI) of the ABB data into ``out``."""
    from typer.testing import CliRunner

    from exocal.cli.app import app

    res = CliRunner().invoke(app, ["import", "industrial-calibration", str(ABB), "--out", str(out)])
    if res.exit_code != 0:
        raise RuntimeError(f"exocal import failed: {res.output}")
    return out


def cli_solve_rms(capture: Path, out: Path) -> tuple[float, float | None, int, list[str]]:
    """``exocal solve CAPTURE`` with default options: (RMS of the fitted model [px], RMS through the rigid
    chain [px], frames used, warnings)."""
    from typer.testing import CliRunner

    from exocal.cli.app import app

    res = CliRunner().invoke(app, ["solve", str(capture), "--out", str(out)])
    cal = out / "calibration.json"
    if not cal.is_file():
        raise RuntimeError(f"exocal solve wrote no calibration.json (exit {res.exit_code}): {res.output[-400:]}")
    data = json.loads(cal.read_text())
    chain = data.get("rms_chain_px")
    return (
        float(data["rms_reprojection_px"]),
        None if chain is None else float(chain),
        int(data["n_poses_used"]),
        list(data.get("warnings", [])),
    )


def median_pnp_rms(det: Detections) -> float:
    """Median per-frame PnP RMS [px] under the given K: how well the corners fit one rigid board pose."""
    K, dist = det.K_given, np.zeros(5) if det.dist_given is None else det.dist_given
    rms = [
        pnp.solve_pnp(o.object_points_m, o.image_points_px, K, dist, covariance=False).rms_px
        for o in det.obs
        if o is not None
    ]
    return float(np.median(rms))


def run_all(
    capture: Path, detectors: list[str], k: int = K_FOLDS, forced: bool = False
) -> list[tuple[Metrics, float, float]]:
    """(metrics, median PnP RMS of the detections, seconds) of every method on every detector."""
    rows = []
    for name in detectors:
        try:
            det = load_detections(capture, name)
        except Exception as exc:  # e.g. exocal's detection of a board kind it does not know yet
            print(f"detector {name}: unavailable ({type(exc).__name__}: {exc})")
            continue
        med = median_pnp_rms(det)
        fitters = [("exocal default", exocal_fitter())]
        if name == "exocal":  # the solver's own alternatives (flags), for comparison with the defaults
            fitters += [(label, exocal_fitter(SolveOptions(**kw))) for label, kw in VARIANTS]
        if forced:  # every single model the default chooses among
            fitters += [(label, exocal_fitter(SolveOptions(**kw))) for label, kw in FORCED]  # type: ignore[arg-type]
        fitters += [("rigid chain, given K", baselines.rigid_fitter)]
        fitters += [(f"OpenCV {m}", baselines.closed_form_fitter(m)) for m in ALL_METHODS]
        for label, fit in fitters:
            t0 = time.perf_counter()
            try:
                m = cross_validate(det, fit, label, k)
            except Exception as exc:
                print(f"{name} / {label}: failed ({type(exc).__name__}: {exc})")
                continue
            rows.append((m, med, time.perf_counter() - t0))
    return rows


def table(rows: list[tuple[Metrics, float, float]]) -> str:
    head = (
        "| detections (median PnP RMS) | method | in-sample chain RMS: all frames / kept (n) | fitted model's "
        f"RMS (kept) | PnP vs chain (in-sample) | {K_FOLDS}-fold held-out RMS | held-out centre mean / median, "
        "corners vs PnP | held-out rot | worst held-out centre |\n|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for m, med, _ in rows:
        own = "=" if m.in_sample_model_rms_px is None else f"{m.in_sample_model_rms_px:.2f} px"
        lines.append(
            f"| {m.detections} ({med:.2f} px) | {m.method} | {m.in_sample_rms_px:.2f} / "
            f"{m.in_sample_used_rms_px:.2f} px ({m.n_used}/{m.n_frames}) | {own} | "
            f"{m.in_sample_pnp_pos_mm:.2f} mm / {m.in_sample_pnp_rot_deg:.2f} deg | {m.heldout_rms_px:.2f} px | "
            f"{m.heldout_centre_mm:.2f} / {m.heldout_centre_median_mm:.2f}, {m.heldout_corner_mm:.2f} mm | "
            f"{m.heldout_rot_deg:.2f} deg | {m.heldout_centre_max_mm:.1f} mm |"
        )
    return "\n".join(lines)


def targets_line(m: Metrics) -> str:
    own = m.in_sample_model_rms_px
    checks = [
        ("" if own is None else f"in-sample RMS of the fitted model {own:.2f} px (rms_reprojection_px), ")
        + f"through the rigid chain {m.in_sample_used_rms_px:.2f} px over the {m.n_used} frames kept, "
        f"{m.in_sample_rms_px:.2f} px over all {m.n_frames} (target <= {TARGETS['in_sample_rms_px']})",
        f"held-out RMS {m.heldout_rms_px:.2f} px (target <= {TARGETS['heldout_rms_px']})",
        f"held-out 3D {m.heldout_centre_mm:.2f} mm (target <= {TARGETS['heldout_centre_mm']})",
        f"industrial_calibration's bars: its residual figure (corner RMS / 2) {m.ic_rms_px:.2f} (< 1.5), "
        f"PnP vs chain {m.in_sample_pnp_pos_mm:.2f} mm (< 6) / {m.in_sample_pnp_rot_deg:.2f} deg (< 1.5)",
    ]
    return f"exocal defaults on {m.detections}: " + "; ".join(checks)


def default_vs_best(rows: list[tuple[Metrics, float, float]], detections: str) -> str:
    """The default's held-out RMS against the best single forced model's (and the plain rigid fit's)."""
    mine = [m for m, _, _ in rows if m.detections == detections]
    secs = {m.method: t / (K_FOLDS + 1) for m, _, t in rows if m.detections == detections}
    default = next((m for m in mine if m.method == "exocal default"), None)
    forced = [m for m in mine if m.method.startswith("forced")]
    plain = next((m for m in mine if m.method == "rigid chain, given K"), None)
    if default is None:
        return f"{detections}: no default row"
    text = f"{detections}: default held-out {default.heldout_rms_px:.3f} px ({secs[default.method]:.2f} s per solve)"
    if forced:
        best = min(forced, key=lambda m: m.heldout_rms_px)
        ratio = default.heldout_rms_px / best.heldout_rms_px
        text += f"; best forced model {best.method}: {best.heldout_rms_px:.3f} px (default / best {ratio:.3f})"
    if plain is not None:
        ratio = default.heldout_rms_px / plain.heldout_rms_px
        text += f"; plain rigid fit {plain.heldout_rms_px:.3f} px (default / plain {ratio:.2f})"
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--detectors", default=",".join(DETECTORS), help=f"comma list of {', '.join(DETECTORS)}")
    ap.add_argument("--forced", action="store_true", help="also every single model the default chooses among")
    args = ap.parse_args()
    print("\n## Real data: industrial_calibration ABB ChArUco (16 poses, static camera)\n")
    if not ABB.is_dir():
        print(f"skipped: {ABB} not found (the real data lives in <repo>/../shared/realdata)")
        return
    with tempfile.TemporaryDirectory(prefix="exocal_realdata_") as tmp:
        capture = import_capture(Path(tmp) / "capture")
        try:
            rms, chain, used, warnings = cli_solve_rms(capture, Path(tmp) / "solve")
            chain_text = "" if chain is None else f" (rms_chain_px: {chain:.3f} px through the rigid chain)"
            print(f"`exocal solve` (defaults): rms_reprojection_px {rms:.3f} px over {used} poses{chain_text}")
            for w in warnings:
                print(f"  warning: {w}")
        except Exception as exc:
            print(f"`exocal solve` (defaults) failed: {type(exc).__name__}: {exc}")
        t0 = time.perf_counter()
        rows = run_all(capture, args.detectors.split(","), forced=args.forced)
        print(table(rows))
        for m, _, _ in rows:
            if m.method == "exocal default":
                print(targets_line(m))
        for det_name in dict.fromkeys(m.detections for m, _, _ in rows):
            print(default_vs_best(rows, det_name))
        print(f"(cross-validation of all methods: {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
