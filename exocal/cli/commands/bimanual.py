"""`exocal bimanual`: both arm bases in one frame from one detection pass split by marker id."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from exocal import __version__
from exocal.baseboard.bimanual import BimanualPose, bimanual_pose, solve_bimanual
from exocal.baseboard.pooled import ArmPoolResult
from exocal.baseboard.tracker import Tracker
from exocal.cli.commands.pool_inputs import (
    CameraName,
    History,
    Inputs,
    Intrinsics,
    Out,
    PoolMethod,
    SimScene,
    Source,
    prepare,
    run_pooling,
)
from exocal.cli.commands.pool_pnp import arm_table, intrinsics_source, overlay_writer, raiden_camera_for, result_model
from exocal.cli.option_groups import expand_option_groups
from exocal.cli.ui import console, error_boundary, warn
from exocal.errors import SolveError
from exocal.geometry import se3
from exocal.schema import BimanualResult, PoolPnpResult


def write_bimanual(out: Path, inputs: Inputs, tracker: Tracker, pose: BimanualPose) -> BimanualResult:
    from exocal.cli.commands.stale_outputs import pool_outputs, remove_stale, say_removed
    from exocal.files import raiden
    from exocal.schema.json_io import atomic_write_with, save_model

    left, right = inputs.arms
    results, T_rl = pose.results, pose.T_right_base_in_left_base
    models: dict[str, PoolPnpResult] = {
        a.name: result_model(inputs, tracker, a, results[a.name]) for a in inputs.arms if a.name in results
    }
    pos_err = rot_err = None
    if T_rl is not None and inputs.scene is not None:
        truth = inputs.scene.truth.T_right_base_in_left_base(left.name, right.name)
        pos_err, rot_err = se3.pose_error(T_rl, truth)
    warnings = list(pose.missing) + [f"{name}: {w}" for name, m in models.items() for w in m.warnings]
    model = BimanualResult(
        exocal_version=__version__,
        world=left.name,
        arms=models,
        T_right_base_in_left_base=None if T_rl is None else T_rl.tolist(),
        T_right_base_in_left_base_pos_err_mm=pos_err,
        T_right_base_in_left_base_rot_err_deg=rot_err,
        warnings=warnings,
    )
    src = intrinsics_source(inputs)
    cams = {raiden.camera_key(inputs.camera_name, n): raiden_camera_for(m, src) for n, m in models.items()}
    quality: dict[str, Any] = {}
    for n, m in models.items():
        quality[f"{n}_pooled_rms_px"] = m.pooled_rms_px
        quality[f"{n}_sigma_pos_mm"] = m.uncertainty.pos_mm
        quality[f"{n}_n_frames_used"] = m.n_frames_used
    # the file's frame: the world (the left base); a partial run that did not see the left arm has only the other
    # arm's base to give its camera in (its entry's reference_frame)
    frame = left.name if left.name in models or not models else next(iter(models))
    rr = raiden.results(cams, raiden.base_frame_name(frame), quality, T_rl)
    out.mkdir(parents=True, exist_ok=True)
    save_model(model, out / "bimanual.json")
    save_model(rr, out / "calibration_results.json")
    written = [out / "bimanual.json", out / "calibration_results.json"]
    for a in inputs.arms:
        if a.name in results:
            write, verdict = overlay_writer(tracker, inputs, a, results[a.name])
            atomic_write_with(out / f"overlay_{a.name}.png", write)
            written.append(out / f"overlay_{a.name}.png")
            console.print(
                f"wrote {out / f'overlay_{a.name}.png'}: {verdict.text}", highlight=False, soft_wrap=True, markup=False
            )
    # e.g. a pool-pnp run's pool_pnp.json, or the overlay of an arm this (partial) run did not see
    say_removed(remove_stale(pool_outputs(out, inputs.station.arms), written))
    return model


def report(model: BimanualResult, out: Path) -> None:
    console.print(arm_table(model.arms))
    if model.T_right_base_in_left_base is not None:
        T = np.asarray(model.T_right_base_in_left_base)
        rpy = np.degrees(se3.R_to_rpy(T[:3, :3]))
        console.print(
            f"right base in left base ({model.world}): xyz "
            + " ".join(f"{v * 1000:.1f}" for v in T[:3, 3])
            + " mm, rpy "
            + " ".join(f"{v:.2f}" for v in rpy)
            + " deg"
        )
    if model.T_right_base_in_left_base_pos_err_mm is not None:
        console.print(
            f"sim error of T_right_base_in_left_base: {model.T_right_base_in_left_base_pos_err_mm:.2f} mm, "
            f"{model.T_right_base_in_left_base_rot_err_deg:.3f} deg"
        )
    for w in model.warnings:
        warn(w)
    from exocal.cli.commands.pool_pnp import written_files
    from exocal.cli.pose_text import print_transforms
    from exocal.files.result_frames import result_transforms

    print_transforms(result_transforms(model), written_files(out, "bimanual.json", list(model.arms)))


def register(app: typer.Typer) -> None:
    @app.command("bimanual")
    @error_boundary
    @expand_option_groups
    def bimanual(
        out: Out,
        station: Annotated[Path, typer.Option("--station", help="Station config JSON with a left and a right arm.")],
        source: Source = None,
        intrinsics: Intrinsics = None,
        allow_partial: Annotated[
            bool, typer.Option("--allow-partial", help="Write one arm when the other is unseen.")
        ] = False,
        history: History = 30,
        top_k: Annotated[int, typer.Option("--top-k", min=1, help="Lowest-residual frames pooled per arm.")] = 10,
        camera_name: CameraName = "scene",
        sim: Annotated[
            bool, typer.Option("--sim", help="Render the YAM bimanual scene and compare with its truth.")
        ] = False,
        scene: SimScene = SimScene(),
        method: PoolMethod = PoolMethod(),
    ) -> None:
        """Place both arm bases in the left base's frame (world) from one scene camera."""
        from exocal.schema.json_io import check_output_folder

        check_output_folder(out, f"--out {out}")  # before any work
        options = method.options()
        inputs = prepare(source, station, None, intrinsics, camera_name, sim, scene)

        def save(tr: Tracker, res: dict[str, ArmPoolResult]) -> None:
            report(write_bimanual(out, inputs, tr, bimanual_pose(res, inputs.arms[0], inputs.arms[1])), out)

        tracker = run_pooling(inputs, history, top_k, options, save)
        if tracker is None:  # a live camera: its panel saved (or quit)
            return
        left, right = inputs.arms
        pose = solve_bimanual(tracker, left, right, top_k)
        if pose.missing and not allow_partial:
            raise SolveError("; ".join(pose.missing) + " (pass --allow-partial to write the other arm's result alone)")
        report(write_bimanual(out, inputs, tracker, pose), out)
