"""Inner fold rules of the model selection, compared on the real capture and the simulator (issue 14).

Run: ``python -m bench.bench_foldrule [--rules a,b] [--skip-real] [--skip-sim]`` (not part of ``make bench``:
an experiment, written up in docs/benchmarks.md). The model selection
(:mod:`exocal.handeye.model_selection`) scores each candidate model by 4-fold held-out prediction with
interleaved folds (frame i in fold i mod 4). Here the same selection runs with other ways of assigning
the frames it sees to its 4 inner folds, in process: ``heldout()`` is wrapped so that its ``folds()``
returns the rule's folds of that call's frames (the fold fits, the scorer and the choice are exocal's
own; the selection's serial path), and a ``w_`` rule re-weights the pooled score from ``heldout()``'s
per-frame RMS. The benchmark's OUTER partition is :mod:`bench.realdata`'s, unchanged. Rules (all
deterministic, 4 folds of equal size):

* ``interleaved``: exocal's rule (the reference);
* ``contiguous``: blocks of consecutive frames in capture order;
* ``pca_pos``: frames sorted along the first principal axis of the hand positions, cut into blocks;
* ``cluster_pos``: balanced nearest-neighbour groups of the hand positions (seed: the free frame farthest
  from the free frames' centroid; the group: its nearest free frames);
* ``pca_desc`` / ``cluster_desc``: the same on a pose descriptor with the orientation in it: the hand's
  position in the base and the base's position in the hand (6 numbers, [m]);
* ``w_<rule>``: the rule's folds, each held-out frame's squared error weighted by its distance to the
  nearest training pose (over the median nearest-neighbour distance of all frames): prediction away from
  the captured poses counts more.

Scores: the real capture (``bench.bench_realdata``'s cross-validation, exocal's default against the best
single forced model) and ``bench.bench_solve``'s selection (default / best forced, one noise draw, joint
noise 0 and 2e-4 rad) and accuracy (camera error, mean over 5 noise seeds) scenes. Hand positions are the
chain motions' translations: both captures here are eye_to_hand (``B_i = T_hand_in_world``).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from exocal.geometry import se3
from exocal.geometry.se3 import Array
from exocal.handeye import heldout as ho
from exocal.handeye import model_selection as ms
from exocal.handeye.chain_model import ChainData, Unknowns

Rule = Callable[[ChainData, int], list[np.ndarray]]


def _positions(data: ChainData) -> Array:
    """(F, 3) [m] the hand in the base (eye_to_hand chain motions)."""
    return data.B[:, :3, 3]


def _descriptor(data: ChainData) -> Array:
    """(F, 6) [m] the hand in the base and the base in the hand: position and (through the lever) orientation."""
    inv = np.stack([se3.invert(b) for b in data.B])
    return np.hstack([data.B[:, :3, 3], inv[:, :3, 3]])


def interleaved(data: ChainData, k: int) -> list[np.ndarray]:
    return [np.arange(f, data.n_frames, k) for f in range(min(k, data.n_frames))]


def contiguous(data: ChainData, k: int) -> list[np.ndarray]:
    return [a for a in np.array_split(np.arange(data.n_frames), k) if len(a)]


def pca_blocks(feature: Callable[[ChainData], Array]) -> Rule:
    def rule(data: ChainData, k: int) -> list[np.ndarray]:
        x = feature(data)
        x = x - x.mean(axis=0)
        _, _, vt = np.linalg.svd(x, full_matrices=False)
        order = np.argsort(x @ vt[0], kind="stable")
        return [np.sort(a) for a in np.array_split(order, k) if len(a)]

    return rule


def balanced_clusters(feature: Callable[[ChainData], Array]) -> Rule:
    def rule(data: ChainData, k: int) -> list[np.ndarray]:
        x = feature(data)
        d = np.linalg.norm(x[:, None] - x[None], axis=2)
        free = np.ones(len(x), dtype=bool)
        out = []
        for size in (len(a) for a in np.array_split(np.arange(len(x)), k)):
            idx = np.flatnonzero(free)
            seed = idx[np.argmax(np.linalg.norm(x[idx] - x[idx].mean(axis=0), axis=1))]
            group = idx[np.argsort(d[seed, idx], kind="stable")][:size]
            free[group] = False
            out.append(np.sort(group))
        return [g for g in out if len(g)]

    return rule


RULES: dict[str, Rule] = {
    "interleaved": interleaved,
    "contiguous": contiguous,
    "pca_pos": pca_blocks(_positions),
    "cluster_pos": balanced_clusters(_positions),
    "pca_desc": pca_blocks(_descriptor),
    "cluster_desc": balanced_clusters(_descriptor),
}
ALL = [*RULES, "w_interleaved", "w_contiguous", "w_pca_pos", "w_cluster_pos"]


def _distance_weights(data: ChainData, folds: list[np.ndarray]) -> Array:
    """(F,) each frame's distance to the nearest training pose of its fold / the median nearest-neighbour distance."""
    p = _positions(data)
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    w = np.zeros(data.n_frames)
    for test in folds:
        train = np.setdiff1d(np.arange(data.n_frames), test)
        w[test] = d[np.ix_(test, train)].min(axis=1)
    nn = np.where(np.eye(len(p), dtype=bool), np.inf, d).min(axis=1)
    return w / np.median(nn)


@contextlib.contextmanager
def fold_rule(name: str) -> Iterator[None]:
    """Within the block, the model selection's inner folds follow rule ``name`` (see the module doc); the
    selection runs its serial path (``select(parallel=False)``: the fold fits of one ``heldout()`` call after
    another, where the wrapper sees them)."""
    weighted = name.startswith("w_")
    rule = RULES[name.removeprefix("w_")]
    orig_heldout, orig_folds, orig_select = ms.heldout, ho.folds, ms.select

    def heldout(
        data: ChainData,
        u_full: Unknowns,
        c: ms.Candidate,
        k: int = ms.FOLDS,
        motion_jacobians: Array | None = None,
        fold_fits: list | None = None,
    ):  # type: ignore[no-untyped-def]
        folds = rule(data, k)
        ho.folds = lambda n_frames, k=k: folds  # type: ignore[assignment]
        try:  # the fold fits keep their held-out frames: a blend is scored on the rule's folds too
            pooled, frame_rms = orig_heldout(data, u_full, c, k, motion_jacobians, fold_fits)
        finally:
            ho.folds = orig_folds
        if not weighted or not np.isfinite(pooled):
            return pooled, frame_rms
        n = np.bincount(data.frame_index, minlength=data.n_frames) * _distance_weights(data, folds)
        return float(np.sqrt(np.sum(n * frame_rms**2) / np.sum(n))), frame_rms

    ms.heldout = heldout  # type: ignore[assignment]
    ms.select = functools.partial(orig_select, parallel=False)  # type: ignore[assignment]
    orig_blend = ms.model_blend.best_blend
    if weighted:  # a blend's score is pooled unweighted: it cannot be set against the rule's weighted scores
        ms.model_blend.best_blend = lambda *a, **k: None  # type: ignore[assignment]
    try:
        yield
    finally:
        ms.heldout, ms.select = orig_heldout, orig_select
        ms.model_blend.best_blend = orig_blend  # type: ignore[method-assign]


def _forced_scores(det, options) -> list[float]:  # type: ignore[no-untyped-def]
    """Held-out RMS [px] of every forced model that solves (one that does not is skipped, as bench_realdata does)."""
    from bench.realdata import cross_validate, exocal_fitter
    from exocal.errors import ExocalError

    out = []
    for o in options:
        with contextlib.suppress(ExocalError):
            out.append(cross_validate(det, exocal_fitter(o), "forced").heldout_rms_px)
    return out


@contextlib.contextmanager
def recorded_choices(into: list[str]) -> Iterator[None]:
    """Within the block, each selection appends "<chosen model> (<best FK-error score / best rigid score>)"."""
    orig = ms.select

    def select(data, *args, **kwargs):  # type: ignore[no-untyped-def]
        sel, fitted = orig(data, *args, **kwargs)
        fk = [s.heldout_rms_px for s in sel.scores if s.candidate.fk_errors]
        rigid = [s.heldout_rms_px for s in sel.scores if not s.candidate.fk_errors]
        c = sel.chosen
        robot = ("FK joints" if c.joint_prior else "FK") if c.fk_errors else "rigid"
        name = f"{robot} {c.intrinsics}{'' if c.free_scale else ' fixed-scale'}"
        into.append(f"{name} ({min(fk) / min(rigid):.2f})" if fk and rigid else name)
        return sel, fitted

    ms.select = select  # type: ignore[assignment]
    try:
        yield
    finally:
        ms.select = orig


def real(rules: list[str]) -> None:
    from bench import realdata_baselines as baselines
    from bench.bench_realdata import FORCED, import_capture
    from bench.realdata import DETECTORS, cross_validate, exocal_fitter, load_detections
    from exocal.handeye.pipeline import SolveOptions

    print("\n## real capture (ABB, 16 poses): exocal default held-out RMS under each inner fold rule\n")
    with tempfile.TemporaryDirectory(prefix="exocal_foldrule_") as tmp:
        capture = import_capture(Path(tmp) / "capture")
        dets = {name: load_detections(capture, name) for name in DETECTORS}
        best, plain = {}, {}
        for name, det in dets.items():
            best[name] = min(_forced_scores(det, [SolveOptions(**kw) for _, kw in FORCED]))  # type: ignore[arg-type]
            plain[name] = cross_validate(det, baselines.rigid_fitter, "plain").heldout_rms_px
        print(f"best forced held-out RMS: {', '.join(f'{n} {v:.3f} px' for n, v in best.items())}")
        print(f"plain rigid fit: {', '.join(f'{n} {v:.3f} px' for n, v in plain.items())}\n")
        print(
            "| inner folds | default / best: markers, OpenCV ChArUco, exocal ChArUco | markers held-out (x plain) "
            "| exocal ChArUco in-sample / held-out | held-out 3D (markers, OpenCV, exocal) | rejected | CPU s / solve |"
        )
        print("|---|---|---|---|---|---|---|")
        choices: dict[str, list[str]] = {r: [] for r in rules}
        for r in rules:
            with fold_rule(r):
                ms_ = {}
                cpu = 0.0
                for name in ("markers", "opencv-charuco", "exocal"):
                    t0 = time.process_time()
                    with recorded_choices(choices[r] if name == "exocal" else []):
                        ms_[name] = cross_validate(dets[name], exocal_fitter(), "exocal default")
                    cpu += (time.process_time() - t0) / 5
            ratios = ", ".join(f"{ms_[n].heldout_rms_px / best[n]:.3f}" for n in ms_)
            mk, ex = ms_["markers"], ms_["exocal"]
            print(
                f"| {r} | {ratios} | {mk.heldout_rms_px:.2f} px ({mk.heldout_rms_px / plain['markers']:.2f}x) "
                f"| {ex.in_sample_model_rms_px or ex.in_sample_used_rms_px:.2f} / {ex.heldout_rms_px:.2f} px "
                f"| {' / '.join(f'{m.heldout_centre_mm:.2f}' for m in ms_.values())} mm "
                f"| {' '.join(str(m.n_frames - m.n_used) for m in ms_.values())} | {cpu / 3:.2f} |",
                flush=True,
            )
        print(
            "\nexocal ChArUco: the model each selection chose (its best FK-error score / best rigid score): "
            "on all frames; on the training frames of outer folds 0..3\n"
        )
        print("| inner folds | all frames | outer folds 0, 1, 2, 3 |\n|---|---|---|")
        for r in rules:
            print(f"| {r} | {choices[r][0]} | {', '.join(choices[r][1:])} |")


def sim(rules: list[str]) -> None:
    from bench import bench_solve as bs
    from bench.bench_realdata import FORCED
    from bench.realdata import Detections, cross_validate, exocal_fitter
    from exocal.geometry.kinematics import panda
    from exocal.handeye.pipeline import SolveOptions, solve_chain

    print("\n## simulator (bench_solve's selection and accuracy scenes) under each inner fold rule\n")
    imgs, _, truth, board = bs._clean_renders()
    arm = panda()
    dets, best = {}, {}
    for jn in (0.0, 2e-4):
        rng = np.random.default_rng(0)
        obs = bs._detect(imgs, board, rng)
        q = [qi + rng.normal(0, jn, 7) for qi in bs._POSES_Q] if jn else list(bs._POSES_Q)
        det = Detections(
            f"sim {jn}", "eye_to_hand", obs, [arm.T_hand_in_world(qi) for qi in q], (1920, 1080), None, None, q, arm
        )
        dets[jn] = det
        best[jn] = min(_forced_scores(det, [SolveOptions(**kw) for lb, kw in FORCED if "--fix-intrinsics" not in lb]))  # type: ignore[arg-type]
    acc_obs = [bs._detect(imgs, board, np.random.default_rng(seed)) for seed in range(5)]
    Th_fk = [arm.T_hand_in_world(qi) for qi in bs._POSES_Q]  # as bench_solve's accuracy scene
    print(
        "| inner folds | selection default / best (joint noise 0, 2e-4 rad) | accuracy: camera error, mean of 5 seeds |"
    )
    print("|---|---|---|")
    for r in rules:
        with fold_rule(r):
            sel = [cross_validate(dets[jn], exocal_fitter(), "default").heldout_rms_px / best[jn] for jn in dets]
            errs = [
                se3.pose_error(
                    solve_chain(
                        o, Th_fk, (1920, 1080), SolveOptions(), joint_positions=list(bs._POSES_Q), robot=arm
                    ).T_cam_in_mount,
                    truth[0],
                )
                for o in acc_obs
            ]
        e = np.mean(errs, axis=0)
        print(f"| {r} | {sel[0]:.3f}, {sel[1]:.3f} | {e[0]:.5f} mm / {e[1]:.5f} deg |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rules", default=",".join(ALL), help=f"comma list of {', '.join(ALL)}")
    ap.add_argument("--skip-real", action="store_true")
    ap.add_argument("--skip-sim", action="store_true")
    args = ap.parse_args()
    rules = args.rules.split(",")
    unknown = [r for r in rules if r.removeprefix("w_") not in RULES]
    if unknown:
        raise SystemExit(f"unknown rule(s) {', '.join(unknown)}: expected some of {', '.join(ALL)}")
    if not args.skip_real:
        real(rules)
    if not args.skip_sim:
        sim(rules)


if __name__ == "__main__":
    main()
