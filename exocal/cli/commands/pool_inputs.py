"""What ``exocal pool-pnp`` and ``exocal bimanual`` share before any output: the command-line
options, input preparation (station, intrinsics, frame source or simulator), and running the
per-frame loop (:class:`exocal.baseboard.tracker.Tracker`) over a finite source with progress, or
a live camera's panel."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from exocal.baseboard.pooled import ArmPoolResult
from exocal.baseboard.station import Station, StationArm, load_station
from exocal.baseboard.tracker import PoolOptions, Tracker
from exocal.cli.ui import console, progress, warn
from exocal.errors import InputFileError
from exocal.schema import CameraIntrinsics

Source = Annotated[
    str | None,
    typer.Argument(help="Folder of images, video file, live camera (opencv:0, realsense[:serial], sim)."),
]
Intrinsics = Annotated[
    Path | None,
    typer.Option("--intrinsics", help="CameraIntrinsics JSON, capture.json or a calibration.json of solve."),
]
Out = Annotated[Path, typer.Option("--out", help="Output folder.")]
History = Annotated[int, typer.Option("--history", min=1, help="Frames kept in the history.")]
CameraName = Annotated[str, typer.Option("--camera-name", help="Camera name in calibration_results.json.")]
SimFrames = Annotated[int, typer.Option("--sim-frames", min=1, help="Frames rendered with --sim.")]
Seed = Annotated[int, typer.Option("--seed", help="Sensor-noise seed with --sim.")]
RobotXml = Annotated[Path | None, typer.Option("--robot-xml", help="YAM MJCF (default: yam-common's).")]
CornerRefine = Annotated[str, typer.Option("--corner-refine", help="edge (edge fits, default) | subpix")]
Pooling = Annotated[
    str,
    typer.Option(
        "--pooling",
        help="photometric (fit the rendered board to the frames' mean image, default) | mean_image "
        "(edge corners re-fitted on the mean image) | corner_union (one PnP on all frames' corners)",
    ),
]


@dataclass(frozen=True)
class SimScene:
    """What ``--sim`` renders: the frames, their sensor-noise seed, the YAM model (an option group, see
    :mod:`exocal.cli.option_groups`)."""

    sim_frames: SimFrames = 30
    seed: Seed = 0
    robot_xml: RobotXml = None


@dataclass(frozen=True)
class PoolMethod:
    """How corners are refined and frames pooled (an option group of :class:`~exocal.baseboard.tracker.PoolOptions`)."""

    corner_refine: CornerRefine = "edge"
    pooling: Pooling = "photometric"

    def options(self) -> PoolOptions:
        return PoolOptions(self.corner_refine, self.pooling)


@dataclass
class Inputs:
    station: Station
    arms: list[StationArm]
    intrinsics: CameraIntrinsics
    source: Any  # exocal.sources.FrameSource
    intrinsics_where: str
    camera_name: str
    scene: Any = None  # exocal.sim.yam.YamScene with --sim


def prepare(
    source: str | None,
    station_path: Path,
    arm_names: list[str] | None,
    intrinsics_path: Path | None,
    camera_name: str,
    sim: bool,
    scene_options: SimScene,
) -> Inputs:
    """Validate every input (nothing is written here); ``arm_names`` None = the bimanual pair (left, right)."""
    from exocal.camera import sources

    station = load_station(station_path)
    arms = [station.arm(n) for n in arm_names] if arm_names is not None else list(station.left_right())
    intr = sources.load_intrinsics(intrinsics_path) if intrinsics_path is not None else None
    where = str(intrinsics_path) if intrinsics_path is not None else "<intrinsics>"
    scene = None
    if sim or source == "sim":
        from exocal.sim.yam import YamScene, YamSimCamera, YamSimSource

        if sim and source not in (None, "sim"):
            raise InputFileError(source, "--sim renders its own frames: give no SOURCE (or 'sim' for the live panel)")
        with console.status("building the YAM scene"):
            scene = YamScene(station, robot_xml=scene_options.robot_xml)
        rng = np.random.default_rng(scene_options.seed)
        src: Any = (
            YamSimSource(scene, scene_options.sim_frames, rng)
            if source is None
            else sources.CameraSource(YamSimCamera(scene, rng))
        )
        if intr is None:
            intr, where = scene.intrinsics, "<sim camera>"
    elif source is None:
        raise InputFileError("SOURCE", "missing: give a folder of images, a video file, a live camera or --sim")
    else:
        src = sources.open_source(source)
    if intr is None:
        hint = src.intrinsics_hint() if hasattr(src, "intrinsics_hint") else None
        if hint is None:
            src.close()
            raise InputFileError("--intrinsics", "missing: this source has no intrinsics of its own; pass --intrinsics")
        intr, where = hint, f"<{src.name} intrinsics>"
    return Inputs(station, arms, intr, src, where, camera_name, scene)


def run_pooling(
    inputs: Inputs,
    history: int,
    top_k: int,
    options: PoolOptions,
    save: Callable[[Tracker, dict[str, ArmPoolResult]], Any],
) -> Tracker | None:
    """The per-frame loop over ``inputs.source``, which is closed afterwards: a finite source's Tracker, or
    None from a live camera, whose panel (:func:`exocal.cli.commands.pool_live.run_live`) calls ``save``."""
    try:
        if inputs.source.live:
            from exocal.cli.commands.pool_live import run_live

            run_live(inputs, history, top_k, save, options=options)
            return None
        return run_batch(inputs, history, options)
    finally:
        inputs.source.close()


def run_batch(inputs: Inputs, history: int, options: PoolOptions) -> Tracker:
    """Process every frame of a finite source."""
    tracker = new_tracker(inputs, history, options)
    total = getattr(inputs.source, "n", None) or (len(inputs.source) if hasattr(inputs.source, "__len__") else None)
    for label, image in progress(inputs.source.frames(), "detecting", total=total):
        tracker.add(label, image)
    return tracker


def new_tracker(inputs: Inputs, history: int, options: PoolOptions) -> Tracker:
    if options.falls_back_to_corner_union:
        warn(
            f"--pooling {options.pooling} re-fits edge corners on the mean image and needs --corner-refine edge: "
            f"with --corner-refine {options.corner_refine} the frames' corners are pooled (corner_union)"
        )
    return Tracker(inputs.arms, inputs.intrinsics, history, options, inputs.intrinsics_where)
