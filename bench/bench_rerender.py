"""Sim accuracy over re-rendered pose sets: the default solve vs every single forced model.

``bench_solve --only accuracy`` renders ONE set of 20 views and re-draws only the sensor noise, so its
camera error is mostly the fixed corner-error pattern of those renders (docs/benchmarks.md, "Inward
corner offset of the sim's markers"). Here each of ``--sets`` pose sets is the 20 poses of
``examples/panda_calib_poses.json`` with every joint jittered by N(0, ``--jitter`` rad) (one seeded
``np.random.Generator``; a view the pose generator's checks refuse, e.g. a link hiding part of the board,
is jittered again: ``--keep-all-views`` keeps them), RE-RENDERED by exocal's sim (the scene of
``exocal solve --sim``; :mod:`bench.rerender_views`), given new sensor noise (2 DN + 0.5 px blur, as
``bench_solve``) and detected. On every set the default solve and
every forced model of ``bench_solve --only selection`` are scored by 4-fold held-out RMS
(``bench.realdata.cross_validate``) and, fitted on all frames, by their camera pose error vs the truth.
The fits pass the Panda model and the joints as ``exocal solve`` does.

Reported per model: mean, median and standard error of the mean (SEM) over the sets of the camera
position / rotation error and of the held-out RMS; default / best forced of the mean held-out RMS and of
the mean camera error; how often the default chose each model; per set, the views with a detected corner
more than ``OFF_TRUTH_PX`` from its true projection. Renders are cached as PNGs under
``--cache`` (default ``<tmp>/exocal_bench_rerender``), keyed by the joint positions and the scene.

Run: ``MUJOCO_GL=egl python -m bench.bench_rerender [--sets 10] [--seed 0]``; ``--quick``: 1 set of
8 views, the fewest the selection scores (a smoke run for the tests).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.rerender_views import (
    OFF_TRUTH_PX,
    Renders,
    accept_as_generator,
    corner_errors_px,
    pose_sets,
    redraw_rejected,
)
from exocal.geometry import se3
from exocal.handeye.pipeline import SolveOptions, solve_chain

ROOT = Path(__file__).resolve().parents[1]
CACHE = Path(tempfile.gettempdir()) / "exocal_bench_rerender"
JITTER_RAD = 0.03  # as bench_solve.honest_sigma
SIGMA_DN, BLUR_PX = 2.0, 0.5  # as bench_solve's accuracy / selection benchmarks
IMAGE_SIZE = (1920, 1080)
QUICK_SETS, QUICK_VIEWS = 1, 8  # 8: the fewest views the 4-fold selection scores


def model_rows() -> list[tuple[str, SolveOptions]]:
    """The default and every forced model of ``bench_solve --only selection`` (the sim gives no K)."""
    from bench.bench_solve import forced_sim_models

    return [("default", SolveOptions()), *forced_sim_models()]


@dataclass(frozen=True)
class ModelScore:
    pos_mm: float  # camera position error vs truth, fit on all frames
    rot_deg: float
    heldout_rms_px: float  # 4-fold held-out RMS
    chosen: str  # the model the solve used on all frames (for a forced model: itself)


def score_set(
    obs: Sequence[Any], q_rad: np.ndarray, T_cam_in_world: np.ndarray, models: Sequence[tuple[str, SolveOptions]]
) -> dict[str, ModelScore]:
    """Every model on one set's detections: held-out RMS and the all-frames fit's camera error.

    ``q_rad`` (n_views, 7) [rad] are the RECORDED joints (the rendered ones plus any FK error drawn by the caller)."""
    from bench.realdata import Detections, Fit, cross_validate, mount_poses
    from exocal.geometry.kinematics import panda

    arm = panda()
    q = [np.asarray(qi) for qi in q_rad]
    det = Detections("sim re-render", "eye_to_hand", list(obs), [arm.T_hand_in_world(qi) for qi in q], IMAGE_SIZE,
                     None, None, list(q))  # fmt: skip
    scores = {}
    for label, base in models:
        full: dict[str, Any] = {}

        def fit(d: Detections, train: list[int], base: SolveOptions = base, full: dict[str, Any] = full) -> Fit:
            opts = dataclasses.replace(base, mode=d.mode, use_frames=train)
            out = solve_chain(d.obs, d.T_hand_in_world, d.image_size, opts, d.joint_positions, arm)
            if len(train) == len(d.detected):
                full["out"] = out
            return Fit(*mount_poses(out), out.K, out.dist, out.board_scale, list(out.used), out.rms_px,
                       out.marker_scale)  # fmt: skip

        m = cross_validate(det, fit, label)
        out = full["out"]
        pos, rot = se3.pose_error(out.T_cam_in_mount, T_cam_in_world)
        scores[label] = ModelScore(pos, rot, m.heldout_rms_px, out.model_label if out.model else label)
    return scores


def _stats(x: Sequence[float]) -> dict[str, float]:
    a = np.asarray(x, dtype=np.float64)
    sem = float(a.std(ddof=1) / np.sqrt(a.size)) if a.size > 1 else float("nan")
    return {"mean": float(a.mean()), "median": float(np.median(a)), "sem": sem}


def summarize(sets: Sequence[dict[str, ModelScore]]) -> dict[str, Any]:
    """Per model: mean / median / SEM over the sets of pos_mm, rot_deg, heldout_rms_px; the default's choices;
    default / best forced (lowest mean) of the mean held-out RMS and of the mean camera position error."""
    labels = list(sets[0])
    per = {
        m: {f: _stats([getattr(s[m], f) for s in sets]) for f in ("pos_mm", "rot_deg", "heldout_rms_px")}
        for m in labels
    }
    forced = [m for m in labels if m != "default"]
    ratios = {}
    for f in ("heldout_rms_px", "pos_mm", "rot_deg"):
        best = min(forced, key=lambda m: per[m][f]["mean"])
        ratios[f] = {"best": best, "ratio": per["default"][f]["mean"] / per[best][f]["mean"]}
    return {
        "n_sets": len(sets),
        "models": per,
        "chosen": dict(Counter(s["default"].chosen for s in sets).most_common()),
        # sets in which the default's model is this forced row's (same model label)
        "chosen_per_model": {m: sum(s["default"].chosen == s[m].chosen for s in sets) for m in forced},
        "default_over_best": ratios,
    }


def format_table(summary: dict[str, Any]) -> str:
    n = summary["n_sets"]
    lines = [
        f"| model | camera pos mean / median +- SEM [mm] | rot mean / median +- SEM [deg] | "
        f"held-out RMS mean +- SEM [px] | chosen by default (of {n}) |",
        "|---|---|---|---|---|",
    ]
    for m, s in summary["models"].items():
        p, r, h = s["pos_mm"], s["rot_deg"], s["heldout_rms_px"]
        chosen = "-" if m == "default" else str(summary["chosen_per_model"][m])
        lines.append(
            f"| {m} | {p['mean']:.5f} / {p['median']:.5f} +- {p['sem']:.5f} | {r['mean']:.5f} / {r['median']:.5f} "
            f"+- {r['sem']:.5f} | {h['mean']:.5f} +- {h['sem']:.5f} | {chosen} |"
        )
    lines.append("")
    lines.append(f"default chose: {summary['chosen']}")
    for f, v in summary["default_over_best"].items():
        lines.append(f"default / best forced ({v['best']}), mean {f}: {v['ratio']:.3f}")
    return "\n".join(lines)


def run(
    n_sets: int,
    seed: int,
    n_views: int | None,
    cache: Path | None,
    jitter_rad: float = JITTER_RAD,
    as_generator: bool = True,
    joint_noise_rad: float = 0.0,
) -> dict[str, Any]:
    """The benchmark's summary; ``as_generator``: views the pose generator's checks refuse
    (:func:`accept_as_generator`) are jittered again; ``joint_noise_rad``: the recorded joints differ from the
    rendered ones by N(0, joint_noise_rad) (robot FK errors, as ``bench_solve``; drawn from a second generator
    seeded ``(seed, 1)``, so the views and the sensor noise stay those of ``joint_noise_rad = 0``)."""
    from bench.bench_solve import _POSES_Q, _detect
    from exocal.geometry.kinematics import panda

    arm = panda()
    q0 = _POSES_Q if n_views is None else _POSES_Q[:n_views]
    rng = np.random.default_rng(seed)
    fk_rng = np.random.default_rng((seed, 1))
    sets_q = pose_sets(rng, q0, n_sets, jitter_rad, arm.lower_rad, arm.upper_rad)
    redrawn = 0
    if as_generator:
        sets_q, redrawn = redraw_rejected(rng, sets_q, q0, jitter_rad, arm.lower_rad, arm.upper_rad,
                                          accept_as_generator())  # fmt: skip
    renders = Renders(cache)
    models = model_rows()
    sets, off_truth = [], []
    t_render = t_solve = 0.0
    try:
        board = renders.board()
        for k, q in enumerate(sets_q):
            c0 = time.process_time()
            imgs = renders.render(q)
            obs = _detect(imgs, board, rng, SIGMA_DN, BLUR_PX)  # noise from the same generator, set after set
            c1 = time.process_time()
            q_rec = q + fk_rng.normal(0.0, joint_noise_rad, q.shape) if joint_noise_rad else q
            s = score_set(obs, q_rec, renders.T_cam_in_world, models)
            c2 = time.process_time()
            t_render, t_solve = t_render + c1 - c0, t_solve + c2 - c1
            worst = corner_errors_px(obs, q)
            off_truth.append(int(np.sum(np.asarray(worst) > OFF_TRUTH_PX)))
            d = s["default"]
            print(f"  set {k}: {sum(o is not None for o in obs)}/{len(obs)} detected, {off_truth[-1]} with a corner "
                  f"> {OFF_TRUTH_PX} px off the truth (worst {np.nanmax(worst):.2f} px); default {d.pos_mm:.4f} mm "
                  f"/ {d.rot_deg:.5f} deg, held-out {d.heldout_rms_px:.4f} px, chose {d.chosen} "
                  f"({c1 - c0:.1f} s render+detect, {c2 - c1:.1f} s solves, CPU)", flush=True)  # fmt: skip
            sets.append(s)
    finally:
        renders.close()
    summary = summarize(sets)
    summary["sets"] = [{m: dataclasses.asdict(sc) for m, sc in s.items()} for s in sets]
    summary["views_off_truth"] = off_truth
    summary["views_redrawn"] = redrawn
    summary["poses_rad"] = sets_q.tolist()  # (n_sets, n_views, 7) the rendered joints
    summary["cpu_s"] = {"render_detect": t_render, "solves": t_solve, "rendered_views": renders.rendered}
    return summary


def main(argv: Sequence[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sets", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jitter", type=float, default=JITTER_RAD, help="joint jitter 1-sigma [rad]")
    ap.add_argument("--joint-noise", type=float, default=0.0, help="recorded joints' FK error 1-sigma [rad]")
    ap.add_argument("--cache", type=Path, default=CACHE)
    ap.add_argument("--no-cache", action="store_true")
    ap.add_argument(
        "--keep-all-views", action="store_true", help="keep views the pose generator's checks refuse (default: redraw)"
    )
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_SETS} sets of {QUICK_VIEWS} views")
    ap.add_argument("--json", type=Path, default=None, help="also write the summary and every set's scores here")
    args = ap.parse_args(argv)
    n_sets, n_views = (QUICK_SETS, QUICK_VIEWS) if args.quick else (args.sets, None)
    print(f"\n## sim accuracy over {n_sets} re-rendered pose sets (joints jittered {args.jitter} rad, joint noise "
          f"{args.joint_noise} rad, seed "
          f"{args.seed}, {SIGMA_DN} DN + {BLUR_PX} px blur), default vs forced models")  # fmt: skip
    summary = run(n_sets, args.seed, n_views, None if args.no_cache else args.cache, args.jitter,
                  not args.keep_all_views, args.joint_noise)  # fmt: skip
    print(format_table(summary))
    if args.json is not None:
        args.json.write_text(json.dumps(summary, indent=1))
    c = summary["cpu_s"]
    print(f"views jittered again (refused by the pose generator's checks): {summary['views_redrawn']}; views with a "
          f"corner > {OFF_TRUTH_PX} px off the truth, per set: {summary['views_off_truth']}")  # fmt: skip
    print(f"CPU: {c['render_detect']:.0f} s render+detect ({c['rendered_views']} views rendered), "
          f"{c['solves']:.0f} s solves")  # fmt: skip
    return summary


if __name__ == "__main__":
    main()
