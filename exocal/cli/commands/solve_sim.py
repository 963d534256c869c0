"""`exocal solve --sim`'s capture: the simulated Panda rendered over a pose list into a capture folder."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from exocal.cli.ui import progress

if TYPE_CHECKING:  # mujoco is imported only when the capture is rendered
    from exocal.sim.scene import RobotScene

EXAMPLE_POSES = Path(__file__).resolve().parents[3] / "examples" / "panda_calib_poses.json"


def simulate_capture(
    folder: Path, poses: Path | None, seed: int, sensor_noise_dn: float, board: str | None = None
) -> tuple[Path, RobotScene]:
    """Render the simulated Panda (hand board ``board``: a preset or spec path) over a pose list into a
    capture folder; returns the folder and the open scene (the caller closes it; the solve's overlay
    picture draws with it, so its model, renderer and uploaded board texture are made once)."""
    from exocal import boards
    from exocal.sim.camera import DEFAULT_CAMERA
    from exocal.sim.capture import CAPTURE_SAMPLES, load_pose_list, write_sim_capture
    from exocal.sim.noise import NoiseDraws
    from exocal.sim.scene import RobotScene

    pose_list = load_pose_list(poses or EXAMPLE_POSES)
    q = np.asarray(pose_list.poses, dtype=np.float64)
    w, h = DEFAULT_CAMERA.image_size  # the scene's camera
    # the frames' noise is drawn on a thread from here on, beside the scene's single-threaded set-up
    rng = np.random.default_rng(seed)
    with NoiseDraws(rng, (h, w, 3), sensor_noise_dn, len(q)) as noise:
        scene = RobotScene(board=None if board is None else boards.load_board(board), offscreen_samples=CAPTURE_SAMPLES)
        try:
            # closed here, not by the garbage collector at exit (which printed "Exception ignored")
            with contextlib.closing(progress(range(len(q)), "rendering sim capture", total=len(q))) as bar:
                tick = lambda _i: next(bar, None)  # noqa: E731
                write_sim_capture(folder, scene, q, rng, sigma_dn=sensor_noise_dn, progress=tick, noise=noise)
        except BaseException:
            scene.close()
            raise
    return folder, scene
