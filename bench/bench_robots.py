"""Any robot: a URDF robot's joint-only capture vs the built-in Panda's; TF-sourced vs joint-sourced hand poses.

Run: ``MUJOCO_GL=egl python -m bench.bench_robots`` (part of ``make bench``).

1. The sim renders the 20 example poses twice: with the built-in Panda and with tests/data/panda.urdf
   (the same kinematics, other visuals). Each is solved from its JOINTS only, with FK from its own
   model (the DH table, or MuJoCo's FK of the URDF), over 5 sensor-noise seeds.
2. ``exocal capture --sim --pose-source tf:world:panda_hand`` records hand poses from the simulated
   arm's TF tree; the same frames are solved again with the FK of the recorded joints.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from exocal.geometry import kinematics, se3
from exocal.handeye.pipeline import SolveOptions, solve_chain
from exocal.vision import detect

ROOT = Path(__file__).resolve().parents[1]
POSES = ROOT / "examples" / "panda_calib_poses.json"
URDF = ROOT / "tests" / "data" / "panda.urdf"
SEEDS = 5


def urdf_vs_builtin() -> None:
    from exocal.sim.capture import load_pose_list
    from exocal.sim.description import DescriptionArm
    from exocal.sim.noise import add_sensor_noise
    from exocal.sim.scene import RobotScene

    q = np.asarray(load_pose_list(POSES).poses)
    print(f"\n## URDF robot vs built-in Panda: joint-only solve, sim ({len(q)} poses, 2 DN + 0.5 px), {SEEDS} seeds")
    for label, xml, hand, model in (
        ("built-in Panda (DH)", None, None, kinematics.panda()),
        ("tests/data/panda.urdf", str(URDF), "panda_hand", DescriptionArm(URDF, "panda_link0", "panda_hand")),
    ):
        with RobotScene(robot_xml=xml, hand_body=hand) as scene:
            imgs = [scene.render(qi) for qi in q]
            T_cam = scene.camera.T_cam_in_world.copy()
            board = scene.board
        Th = [model.T_hand_in_world(qi) for qi in q]  # FK from the joints, by this robot's own model
        errs = []
        for seed in range(SEEDS):
            rng = np.random.default_rng(seed)
            obs = []
            for im in imgs:
                o, _ = detect.detect_board(add_sensor_noise(im, rng, 2.0, 0.5), board)
                obs.append(o if o.n_corners else None)
            out = solve_chain(obs, Th, (1920, 1080), SolveOptions(), joint_positions=list(q), robot=model)
            errs.append(se3.pose_error(out.T_cam_in_mount, T_cam))
        p, r = np.mean(errs, axis=0)
        print(f"  {label:<22s}: camera {p:.4f} mm / {r:.5f} deg (mean), worst {max(e[0] for e in errs):.4f} mm")


def tf_vs_joints() -> None:
    exe = [sys.executable, "-c", "from exocal.cli.app import main; main()"]
    fast = ["--max-velocity", "10", "--duration", "0.05", "--sim-lag", "0.005", "--settle-tol", "0.002"]
    with tempfile.TemporaryDirectory() as tmp:
        cap, capj = Path(tmp) / "tf", Path(tmp) / "joints"
        args = ["capture", "--out", str(cap), "--poses", str(POSES), "--camera", "sim:0.5", "--sim", "--auto"]
        r = subprocess.run([*exe, *args, *fast, "--pose-source", "tf:world:panda_hand"], capture_output=True, text=True)
        if r.returncode != 0:
            print(f"  TF capture failed: {r.stdout[-400:]} {r.stderr[-400:]}")
            return
        raw = json.loads((cap / "capture.json").read_text())
        arm = kinematics.panda()
        d_pose = max(
            float(np.abs(np.asarray(f["T_hand_in_world"]) - arm.T_hand_in_world(f["joint_positions"])).max())
            for f in raw["frames"]
        )
        subprocess.run(["cp", "-r", str(cap), str(capj)], check=True)
        for f in raw["frames"]:
            f["T_hand_in_world"] = arm.T_hand_in_world(f["joint_positions"]).tolist()
        (capj / "capture.json").write_text(json.dumps(raw))
        cals = []
        for c in (cap, capj):
            subprocess.run([*exe, "solve", str(c), "--out", str(c) + "_sol"], capture_output=True, check=True)
            cals.append(json.loads(Path(str(c) + "_sol", "calibration.json").read_text()))
        n = len(raw["frames"])
        print(f"\n## TF-sourced vs joint-sourced hand poses (exocal capture --sim, {n} frames, sim:0.5)")
        print(f"  max |T_hand_in_world(TF) - FK(joints)| entry: {d_pose:.2e}")
        for key in ("T_cam_world", "T_hand_board"):
            a, b = (np.asarray(c[key]) for c in cals)
            print(f"  {key}: translation difference {np.linalg.norm(a[:3, 3] - b[:3, 3]):.2e} m")
        print(f"  camera error vs truth (TF-sourced): {cals[0]['T_cam_world_pos_err_mm']:.4f} mm")


def main() -> None:
    urdf_vs_builtin()
    tf_vs_joints()


if __name__ == "__main__":
    main()
