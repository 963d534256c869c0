"""`exocal pool-pnp`: the scene camera's pose in one arm base from PnP pooled over many frames.

Also holds what ``exocal bimanual`` shares after pooling: result models, the table and the writes
(the inputs and options are in :mod:`exocal.cli.commands.pool_inputs`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from exocal import __version__, boards
from exocal.baseboard.pooled import ArmPoolResult, draw_overlay
from exocal.baseboard.station import StationArm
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
from exocal.cli.option_groups import expand_option_groups
from exocal.cli.ui import console, error_boundary, warn
from exocal.geometry import se3
from exocal.report.verdict import Verdict
from exocal.schema import PoolPnpResult, PoseSigma

POOLING_LABELS = {
    "photometric": "photometric fit to the mean image",
    "mean_image": "corners of the mean image",
    "corner_union": "corner union",
}


def uncertainty_method(pooled: Any) -> str:
    """How the reported 1-sigma of a :class:`exocal.pool.PooledPose` was made (written to pool_pnp.json)."""
    if pooled.noise_model == "pixels":
        noise = "s^2 (J^T J)^-1 of the photometric fit to the mean image's pixels (pose block, blur included)"
    else:
        noise = (
            "cluster-robust sandwich covariance of the pooled corners at the pooled pose, one cluster per physical "
            "corner (errors of a corner may repeat across frames of the static scene), floored by the "
            "independent-corner covariance"
        )
    return f"{noise}, plus a static floor of {pooled.static_corner_px:g} px per corner that pooling cannot reduce"


def sigma_model(s: Any) -> PoseSigma:
    return PoseSigma.model_validate(s.as_dict())


def result_model(inputs: Inputs, tracker: Tracker, arm: StationArm, res: ArmPoolResult) -> PoolPnpResult:
    pooler = tracker.poolers[arm.name]
    intr = inputs.intrinsics
    pos_err = rot_err = None
    if inputs.scene is not None:
        pos_err, rot_err = se3.pose_error(res.T_cam_in_base, inputs.scene.truth.T_cam_in_base(arm.name))
    return PoolPnpResult(
        exocal_version=__version__,
        arm=arm.name,
        camera=inputs.camera_name,
        T_cam_in_base=res.T_cam_in_base.tolist(),
        K=intr.K,
        dist=list(intr.dist),
        image_size=intr.image_size,
        n_frames_seen=pooler.n_seen,
        n_frames_detected=pooler.n_detected,
        n_frames_used=res.pooled.n_frames,
        pooled_rms_px=res.pooled.rms_px,
        pooling_method=res.pooled.method,
        single_frame_pos_spread_mm=res.spread_mm,
        uncertainty=sigma_model(res.sigma),
        frames_used=res.pooled.labels,
        T_cam_in_base_pos_err_mm=pos_err,
        T_cam_in_base_rot_err_deg=rot_err,
        warnings=pooler.warnings(res, intr.image_size[1]),
        board=arm.board,  # whole: verify checks with this geometry, a board file's as much as a preset's
        T_board_in_base=arm.T_board_in_base.tolist(),
        mirror_x=arm.mirror_x,
        T_board_in_cam=res.pooled.T_board_in_cam.tolist(),
        median_marker_px=pooler.median_marker_px,
        uncertainty_method=uncertainty_method(res.pooled),
        uncertainty_independent=sigma_model(res.sigma_independent),
    )


def overlay_writer(
    tracker: Tracker, inputs: Inputs, arm: StationArm, res: ArmPoolResult
) -> tuple[Callable[[Path], None], Verdict]:
    """The overlay picture of ``arm`` (its best frame) as a writer for an atomic write, and its verdict."""
    import cv2

    from exocal.report import pictures
    from exocal.report.verdict import detection_verdict, with_banner

    _, image, est = tracker.best[arm.name]
    edge = max(boards.extent_m(arm.board))
    img = draw_overlay(
        image,
        inputs.intrinsics.K,
        inputs.intrinsics.dist,
        res.pooled.T_board_in_cam,
        est.object_points_m,
        est.image_points_px,
        axis_length_m=0.5 * edge,
    )
    n_markers, n_expected = len(est.corner_keys) // 4, len(arm.board.ids)
    if arm.board.kind == "charuco":  # its points are chessboard corners: count those
        n_markers, n_expected = len(est.corner_keys), len(boards.geometry(arm.board).points)
    verdict = detection_verdict(
        n_markers, n_expected, est.marker_px, res.pooled.rms_px, what=f"{arm.side} arm '{arm.name}'"
    )
    size = "-" if est.marker_px is None else f"{est.marker_px:.0f} px"
    caption = [
        f"{arm.side} arm '{arm.name}': best frame {est.label}",
        f"{n_markers}/{len(arm.board.ids)} markers, {size}, pooled residual {res.pooled.rms_px:.2f} px "
        f"over {res.pooled.n_frames} frames; axes: board, {arm.side} base",
    ]
    img = pictures.board_view(
        img, est.image_points_px, caption, np.asarray(inputs.intrinsics.K), np.asarray(inputs.intrinsics.dist),
        se3.invert(res.T_cam_in_base), f"{arm.side} base ({arm.name})",
    )  # fmt: skip
    img = with_banner(img, verdict)

    def write(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"cv2.imwrite failed for {tmp}")

    return write, verdict


def arm_table(results: dict[str, PoolPnpResult]) -> Any:
    from rich.table import Table

    t = Table(title="pooled PnP: camera pose in the arm base")
    t.add_column("")
    for name in results:
        t.add_column(name, justify="right")

    def row(label: str, fn: Callable[[PoolPnpResult], str]) -> None:
        t.add_row(label, *(fn(r) for r in results.values()))

    row("frames seen / detected / used", lambda r: f"{r.n_frames_seen} / {r.n_frames_detected} / {r.n_frames_used}")
    row("pooled residual (px)", lambda r: f"{r.pooled_rms_px:.3f}")
    row("pooled on", lambda r: POOLING_LABELS.get(r.pooling_method or "", "-"))
    row("median marker (px)", lambda r: "-" if r.median_marker_px is None else f"{r.median_marker_px:.0f}")
    row("single-frame spread (mm)", lambda r: f"{r.single_frame_pos_spread_mm:.2f}")
    row("1-sigma position (mm)", lambda r: f"{r.uncertainty.pos_mm:.2f}")
    row("1-sigma rotation (deg)", lambda r: f"{r.uncertainty.rot_deg:.3f}")
    row("camera xyz in base (mm)", lambda r: " ".join(f"{v * 1000:.1f}" for v in np.asarray(r.T_cam_in_base)[:3, 3]))
    if any(r.T_cam_in_base_pos_err_mm is not None for r in results.values()):
        row("sim error (mm)", lambda r: f"{r.T_cam_in_base_pos_err_mm or 0.0:.2f}")
        row("sim error (deg)", lambda r: f"{r.T_cam_in_base_rot_err_deg or 0.0:.3f}")
    return t


def raiden_camera_for(r: PoolPnpResult, source: str) -> Any:
    from exocal.files import raiden

    return raiden.raiden_camera(r.T_cam_in_base, r.K, r.dist, r.image_size, r.arm, r.n_frames_used, source)


def intrinsics_source(inputs: Inputs) -> str:
    return (
        "simulation"
        if inputs.scene is not None and inputs.intrinsics_where == "<sim camera>"
        else inputs.intrinsics_where
    )


def write_pool_outputs(
    out: Path, inputs: Inputs, tracker: Tracker, arm: StationArm, res: ArmPoolResult
) -> PoolPnpResult:
    from exocal.cli.commands.stale_outputs import pool_outputs, remove_stale, say_removed
    from exocal.files import raiden
    from exocal.schema.json_io import atomic_write_with, save_model

    model = result_model(inputs, tracker, arm, res)
    cam = raiden_camera_for(model, intrinsics_source(inputs))
    quality = {
        "pooled_rms_px": model.pooled_rms_px,
        "n_frames_used": model.n_frames_used,
        "sigma_pos_mm": model.uncertainty.pos_mm,
        "sigma_rot_deg": model.uncertainty.rot_deg,
        "single_frame_pos_spread_mm": model.single_frame_pos_spread_mm,
    }
    rr = raiden.results({inputs.camera_name: cam}, raiden.base_frame_name(arm.name), quality)
    out.mkdir(parents=True, exist_ok=True)
    save_model(model, out / "pool_pnp.json")
    save_model(rr, out / "calibration_results.json")
    write, verdict = overlay_writer(tracker, inputs, arm, res)
    atomic_write_with(out / f"overlay_{arm.name}.png", write)
    console.print(
        f"wrote {out / f'overlay_{arm.name}.png'}: {verdict.text}", highlight=False, soft_wrap=True, markup=False
    )
    written = [out / n for n in ("pool_pnp.json", "calibration_results.json", f"overlay_{arm.name}.png")]
    say_removed(remove_stale(pool_outputs(out, inputs.station.arms), written))  # e.g. a bimanual run's files
    return model


def written_files(out: Path, result_name: str, arms: list[str]) -> list[Path]:
    """The files a pool-pnp / bimanual run wrote into ``out``."""
    names = [result_name, "calibration_results.json", *(f"overlay_{a}.png" for a in arms)]
    return [out / n for n in names if (out / n).is_file()]


def report(results: dict[str, PoolPnpResult], out: Path) -> None:
    from exocal.cli.pose_text import print_transforms
    from exocal.files.result_frames import result_transforms

    console.print(arm_table(results))
    for r in results.values():
        for w in r.warnings:
            warn(f"{r.arm}: {w}")
    transforms = [t for r in results.values() for t in result_transforms(r)]
    print_transforms(transforms, written_files(out, "pool_pnp.json", list(results)))


def register(app: typer.Typer) -> None:
    @app.command("pool-pnp")
    @error_boundary
    @expand_option_groups
    def pool_pnp(
        out: Out,
        station: Annotated[
            Path, typer.Option("--station", help="Station config JSON (exocal.station/1, see docs/formats.md).")
        ],
        arm: Annotated[str, typer.Option("--arm", help="Arm name in the station.")],
        source: Source = None,
        intrinsics: Intrinsics = None,
        history: History = 30,
        top_k: Annotated[int, typer.Option("--top-k", min=1, help="Lowest-residual frames pooled.")] = 10,
        camera_name: CameraName = "scene",
        sim: Annotated[
            bool, typer.Option("--sim", help="Render a YAM scene and compare with its ground truth.")
        ] = False,
        scene: SimScene = SimScene(),
        method: PoolMethod = PoolMethod(),
    ) -> None:
        """Camera pose in one arm base from PnP pooled over many frames of its base board."""
        from exocal.schema.json_io import check_output_folder

        check_output_folder(out, f"--out {out}")  # before any work
        options = method.options()
        inputs = prepare(source, station, [arm], intrinsics, camera_name, sim, scene)
        the_arm = inputs.arms[0]

        def save(tr: Tracker, res: dict[str, ArmPoolResult]) -> None:
            report({the_arm.name: write_pool_outputs(out, inputs, tr, the_arm, res[the_arm.name])}, out)

        tracker = run_pooling(inputs, history, top_k, options, save)
        if tracker is None:  # a live camera: its panel saved (or quit)
            return
        res = tracker.solve(the_arm.name, top_k)
        model = write_pool_outputs(out, inputs, tracker, the_arm, res)
        report({the_arm.name: model}, out)
