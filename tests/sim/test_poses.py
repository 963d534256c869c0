"""The example pose list: valid, within limits, spread in orientation, whole board seen in every pose."""

from __future__ import annotations

import json
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

from exocal.errors import ExocalError, InputFileError
from exocal.geometry import kinematics, se3
from exocal.sim import poses as gen
from exocal.sim.camera import DEFAULT_CAMERA
from exocal.sim.capture import CAPTURE_SAMPLES, load_pose_list
from exocal.sim.render_check import check_render
from exocal.sim.scene import DEFAULT_T_BOARD_IN_HAND, RobotScene

EXAMPLE = "examples/panda_calib_poses.json"
MIN_POSES = 17
MIN_SPREAD_DEG = 30.0  # max pairwise board rotation
MIN_TILT_SPREAD_DEG = 30.0  # max pairwise angle between board normals (out-of-plane part)
MIN_AXIS_EIG = 0.05  # 2nd and 3rd normalised eigenvalue of the rotation-axis scatter (not one axis)
MIN_MEDIAN_MARKER_PX = 40.0
MIN_MARKER_PX = 30.0
MAX_PNP_ERR_MM = 3.0  # PnP with the true K on a clean render vs ground truth


def rotation_spread(Rs: np.ndarray) -> tuple[float, np.ndarray]:
    """(max pairwise angle [deg], normalised eigenvalues (3,) of sum theta^2 a a^T over pairs).

    The eigenvalues (descending, sum 1) show rotation-axis diversity: (1, 0, 0) is one axis only.
    """
    R = np.asarray(Rs, dtype=np.float64).reshape(-1, 3, 3)
    best = 0.0
    M = np.zeros((3, 3))
    for i, j in combinations(range(len(R)), 2):
        rv = se3.R_to_rotvec(R[i].T @ R[j])
        best = max(best, float(np.linalg.norm(rv)))
        M += np.outer(rv, rv)
    eig = np.sort(np.linalg.eigvalsh(M))[::-1]
    return float(np.degrees(best)), eig / max(eig.sum(), 1e-12)


def board_rotations(poses) -> np.ndarray:
    arm = kinematics.panda()
    T_world_in_cam = se3.invert(DEFAULT_CAMERA.T_cam_in_world)
    return np.array([(T_world_in_cam @ arm.T_hand_in_world(q) @ DEFAULT_T_BOARD_IN_HAND)[:3, :3] for q in poses])


def test_example_list_is_valid_and_spread():
    plist = load_pose_list(EXAMPLE)
    assert plist.robot == "panda" and len(plist.poses) >= MIN_POSES
    R = board_rotations(plist.poses)
    spread_deg, eig = rotation_spread(R)
    normals = R[:, :, 2]
    tilt = max(np.degrees(np.arccos(np.clip(a @ b, -1, 1))) for a, b in combinations(normals, 2))
    print(
        f"\n{len(plist.poses)} poses: max pairwise rotation {spread_deg:.1f} deg, normals {tilt:.1f} deg, "
        f"axis eigenvalues {np.round(eig, 3)}"
    )
    assert spread_deg > MIN_SPREAD_DEG and tilt > MIN_TILT_SPREAD_DEG
    assert eig[1] > MIN_AXIS_EIG and eig[2] > MIN_AXIS_EIG


@pytest.mark.slow
def test_every_example_pose_sees_the_whole_board_at_1080p():
    plist = load_pose_list(EXAMPLE)
    sizes = []
    # rendered as `solve --sim` captures them (no multisampling: the renders it made earlier in the session
    # come from the render cache); measured: the same markers, PnP errors (max 0.269 mm) and marker sizes
    # (min 36.5 px, median 44.8 px) as with the default 4 samples per pixel
    with RobotScene(offscreen_samples=CAPTURE_SAMPLES) as scene:
        for i, q in enumerate(plist.poses):
            check = check_render(scene, q, scene.render(q))
            assert check.n_markers == len(scene.board.ids), f"pose {i}: {check.n_markers} markers"
            assert check.pose_err is not None and check.pose_err[0] < MAX_PNP_ERR_MM, f"pose {i}: {check.pose_err}"
            sizes.append(check.marker_px)
    print(f"\nmarker px min {min(sizes):.1f} median {np.median(sizes):.1f} max {max(sizes):.1f}")
    assert min(sizes) > MIN_MARKER_PX and np.median(sizes) > MIN_MEDIAN_MARKER_PX


@pytest.mark.slow
def test_generator_is_seeded_and_its_poses_pass_its_checks():
    a = gen.generate_calib_poses(np.random.default_rng(5), n=6, n_candidates=1500)
    b = gen.generate_calib_poses(np.random.default_rng(5), n=6, n_candidates=1500)
    np.testing.assert_array_equal(a, b)
    arm = kinematics.panda()
    from exocal import boards

    spec = boards.load_board("even-larger-4x4")
    for q in a:
        kinematics.check_joint_limits(arm, q)
        assert gen.pose_features(arm, q, DEFAULT_CAMERA, DEFAULT_T_BOARD_IN_HAND, spec) is not None
    # the accept callback has the last word
    seen = []
    c = gen.generate_calib_poses(
        np.random.default_rng(5), n=3, n_candidates=1500, accept=lambda q: seen.append(q) is None and len(seen) % 2 == 0
    )
    assert len(c) == 3 and len(seen) == 6


def test_load_pose_list_errors(tmp_path):
    good = json.loads(Path(EXAMPLE).read_text())
    bad_count = dict(good, poses=[[0.0] * 6])
    p = tmp_path / "count.json"
    p.write_text(json.dumps(bad_count))
    with pytest.raises(ExocalError, match=r"poses\[0\]: expected 7 joints"):
        load_pose_list(p)
    beyond = dict(good, poses=[[*good["poses"][0][:3], 0.5, *good["poses"][0][4:]]])
    p.write_text(json.dumps(beyond))
    with pytest.raises(ExocalError, match=r"panda_joint4 = 0.5000 rad is outside its limits"):
        load_pose_list(p)
    p.write_text(json.dumps(dict(good, joint_names=["a"] * 7)))
    with pytest.raises(
        InputFileError, match=r"do not name the joints of panda: expected panda_joint1, .* \(in any order\)"
    ):
        load_pose_list(p)
    p.write_text(json.dumps(dict(good, format="exocal.poses/9")))
    with pytest.raises(InputFileError, match=r"is an exocal\.poses/9 file; expected exocal\.poses/1"):
        load_pose_list(p)


def test_a_pose_list_is_read_by_its_joint_names(tmp_path):
    """Values go to the joints their names say: a list in another order (or an FR3 list for the Panda) is reordered,
    never driven as it stands."""
    good = json.loads(Path(EXAMPLE).read_text())
    want = np.asarray(load_pose_list(EXAMPLE).poses)
    order = [2, 1, 0, 3, 6, 5, 4]
    permuted = dict(
        good, joint_names=[good["joint_names"][k] for k in order], poses=[[q[k] for k in order] for q in good["poses"]]
    )
    p = tmp_path / "permuted.json"
    p.write_text(json.dumps(permuted))
    np.testing.assert_array_equal(np.asarray(load_pose_list(p).poses), want)
    p.write_text(json.dumps(dict(permuted, joint_names=[n.replace("panda_", "fr3_") for n in permuted["joint_names"]])))
    np.testing.assert_array_equal(np.asarray(load_pose_list(p).poses), want)
    p.write_text(json.dumps(dict(good, joint_names=[*good["joint_names"][:6], good["joint_names"][0]])))
    with pytest.raises(InputFileError, match="do not name the joints of panda"):  # joint1 twice, joint7 missing
        load_pose_list(p)


EIH_EXAMPLE = Path("examples/panda_eye_in_hand_poses.json")
HOLDOUT_EXAMPLE = Path("examples/panda_holdout_poses.json")


@pytest.mark.slow
def test_eye_in_hand_example_sees_the_whole_board_and_is_well_conditioned() -> None:
    from exocal import boards
    from exocal.handeye import planning
    from exocal.sim.scene import DEFAULT_BOARD, DEFAULT_T_BOARD_IN_WORLD, DEFAULT_T_CAM_IN_HAND
    from exocal.vision import detect

    arm = kinematics.panda()
    q = np.asarray(load_pose_list(EIH_EXAMPLE).poses)
    board = boards.load_board(DEFAULT_BOARD)
    Th = [arm.T_hand_in_world(qi) for qi in q]
    p = planning.plan(
        Th, DEFAULT_T_CAM_IN_HAND, DEFAULT_T_BOARD_IN_WORLD, DEFAULT_CAMERA.K, DEFAULT_CAMERA.image_size, board,
        mode="eye_in_hand",
    )  # fmt: skip
    assert len(q) == 16 and p.visible == list(range(16)) and p.verdict() == (True, [])
    with RobotScene(mode="eye_in_hand") as scene:  # the rendered wrist view of two poses shows every marker
        for i in (0, len(q) - 1):
            obs, _ = detect.detect_board(scene.render(q[i]), scene.board)
            assert len(obs.ids) == len(board.ids), i


def test_holdout_example_differs_from_the_calibration_list() -> None:
    calib = np.asarray(load_pose_list(Path("examples/panda_calib_poses.json")).poses)
    held = np.asarray(load_pose_list(HOLDOUT_EXAMPLE).poses)
    assert len(held) == 6
    assert min(np.abs(a - b).max() for a in calib for b in held) > 0.25  # [rad] no held-out pose is a calibration pose
