"""ROS exports: every format parsed back (shell words, launch.py AST, URDF XML, YAML, JSON) recomposes the 4x4."""

from __future__ import annotations

import ast
import re
import shlex
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import result_samples
import yaml
from result_samples import T_from_xyz_quat_xyzw, T_from_xyz_rpy

from exocal.errors import ExocalError
from exocal.files import result_frames, ros_export
from exocal.schema import TransformExport

TOL = 1e-9  # recomposed 4x4 vs the result, per element


def _from_args(words: list[str]) -> tuple[str, str, np.ndarray]:
    a = {words[i]: words[i + 1] for i in range(0, len(words), 2)}
    xyz = [float(a[k]) for k in ("--x", "--y", "--z")]
    q = [float(a[k]) for k in ("--qx", "--qy", "--qz", "--qw")]
    return a["--frame-id"], a["--child-frame-id"], T_from_xyz_quat_xyzw(xyz, q)


def parse_static_tf(text: str) -> list[tuple[str, str, np.ndarray]]:
    out = []
    for line in text.splitlines():
        words = shlex.split(line, comments=True)
        if not words or words == ["wait"]:
            continue
        words = [w for w in words if w != "&"]
        assert words[:4] == ["ros2", "run", "tf2_ros", "static_transform_publisher"], line
        out.append(_from_args(words[4:]))
    return out


def parse_launch(text: str) -> list[tuple[str, str, np.ndarray]]:
    tree = ast.parse(text)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "Node":
            kw = {k.arg: ast.literal_eval(k.value) for k in node.keywords}
            assert kw["package"] == "tf2_ros" and kw["executable"] == "static_transform_publisher"
            out.append(_from_args(kw["arguments"]))
    return out


def parse_urdf(text: str) -> list[tuple[str, str, np.ndarray]]:
    root = ET.fromstring(text)
    assert root.tag == "robot"
    links = {link.get("name") for link in root.findall("link")}
    out = []
    for j in root.findall("joint"):
        assert j.get("type") == "fixed"
        parent, child = j.find("parent").get("link"), j.find("child").get("link")  # type: ignore[union-attr]
        assert parent in links and child in links
        o = j.find("origin")
        xyz = [float(v) for v in o.get("xyz").split()]  # type: ignore[union-attr]
        rpy = [float(v) for v in o.get("rpy").split()]  # type: ignore[union-attr]
        out.append((parent, child, T_from_xyz_rpy(xyz, rpy)))
    return out


def parse_yaml(text: str) -> list[tuple[str, str, np.ndarray]]:
    out = []
    for doc in yaml.safe_load_all(text):
        t, r = doc["translation"], doc["rotation"]
        T = T_from_xyz_quat_xyzw([t["x"], t["y"], t["z"]], [r["x"], r["y"], r["z"], r["w"]])
        out.append((doc["parent"], doc["child"], T))
    return out


def parse_json(text: str) -> list[tuple[str, str, np.ndarray]]:
    ex = TransformExport.model_validate_json(text)
    out = []
    for t in ex.transforms:
        T = T_from_xyz_quat_xyzw(t.xyz_m, t.quat_xyzw)
        np.testing.assert_allclose(T_from_xyz_rpy(t.xyz_m, t.rpy_rad), T, atol=TOL)  # rpy agrees with the quaternion
        out.append((t.parent, t.child, T))
    return out


PARSERS = {
    "static-tf": parse_static_tf,
    "ros2-launch": parse_launch,
    "urdf": parse_urdf,
    "easy-handeye": parse_yaml,
    "json": parse_json,
}


def results(seed: int) -> dict[str, object]:
    rng = np.random.default_rng(seed)
    return {
        "eye_to_hand": result_samples.calibration(rng, "eye_to_hand"),
        "eye_in_hand": result_samples.calibration(rng, "eye_in_hand"),
        "pool_pnp": result_samples.pool(rng),
        "bimanual": result_samples.bimanual(rng),
    }


def expected(kind: str, res, convention: str) -> list[tuple[str, str, np.ndarray]]:
    """What each result must export, written out from the result's own fields."""
    L = result_frames.T_LINK_IN_OPTICAL if convention == "link" else np.eye(4)
    suffix = "_optical_frame" if convention == "optical" else "_link"
    if kind == "eye_to_hand":
        return [("world", "camera" + suffix, np.asarray(res.T_cam_world) @ L)]
    if kind == "eye_in_hand":
        return [("hand", "camera" + suffix, np.asarray(res.T_cam_hand) @ L)]
    if kind == "pool_pnp":
        return [("arm2_arm_base", "scene" + suffix, np.asarray(res.T_cam_in_base) @ L)]
    return [
        ("arm2_arm_base", "scene" + suffix, np.asarray(res.arms["arm2"].T_cam_in_base) @ L),
        ("arm2_arm_base", "arm1_arm_base", np.asarray(res.T_right_base_in_left_base)),
    ]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("convention", ["optical", "link"])
@pytest.mark.parametrize("fmt", ros_export.FORMATS)
@pytest.mark.parametrize("kind", ["eye_to_hand", "eye_in_hand", "pool_pnp", "bimanual"])
def test_every_format_parses_back_to_the_result(kind: str, fmt: str, convention: str, seed: int) -> None:
    res = results(seed)[kind]
    text = ros_export.render(result_frames.result_transforms(res, convention=convention), fmt, "r.json", convention)
    got = PARSERS[fmt](text)
    want = expected(kind, res, convention)
    assert [(p, c) for p, c, _ in got] == [(p, c) for p, c, _ in want]
    for (_, _, T_got), (_, _, T_want) in zip(got, want, strict=True):
        np.testing.assert_allclose(T_got, T_want, atol=TOL, rtol=0)


def test_optical_to_link_rotation_is_pinned() -> None:
    """ROS camera_link: x forward, y left, z up; its axes in the optical frame are (0,0,1), (-1,0,0), (0,-1,0)."""
    R = result_frames.R_LINK_IN_OPTICAL
    np.testing.assert_array_equal(R, [[0, -1, 0], [0, 0, -1], [1, 0, 0]])
    np.testing.assert_array_equal(R[:, 0], [0, 0, 1])  # forward = optical z
    np.testing.assert_array_equal(R[:, 1], [-1, 0, 0])  # left = -optical x
    np.testing.assert_array_equal(R[:, 2], [0, -1, 0])  # up = -optical y
    # the usual ROS camera_link -> optical static transform: rpy (-pi/2, 0, -pi/2) is the inverse
    np.testing.assert_allclose(T_from_xyz_rpy([0, 0, 0], [-np.pi / 2, 0, -np.pi / 2])[:3, :3], R.T, atol=1e-15)


def test_parent_and_child_override_the_names() -> None:
    res = results(3)["bimanual"]
    ts = result_frames.result_transforms(res, parent="table", child="cam_color_optical_frame")
    assert [(t.parent, t.child) for t in ts] == [("table", "cam_color_optical_frame"), ("table", "arm1_arm_base")]


def test_partial_bimanual_exports_the_camera_in_the_seen_base() -> None:
    res = results(4)["bimanual"]
    only_right = res.model_copy(update={"arms": {"arm1": res.arms["arm1"]}, "T_right_base_in_left_base": None})
    (t,) = result_frames.result_transforms(only_right)
    assert (t.parent, t.child) == ("arm1_arm_base", "scene_optical_frame")
    np.testing.assert_array_equal(t.T_child_in_parent, np.asarray(res.arms["arm1"].T_cam_in_base))
    with pytest.raises(
        ExocalError, match=r"--parent left_base_link: the bimanual result is partial .* pool-pnp --arm arm1"
    ):
        result_frames.result_transforms(only_right, parent="left_base_link")  # the right base is not the left one
    only_left = res.model_copy(update={"arms": {"arm2": res.arms["arm2"]}, "T_right_base_in_left_base": None})
    (t,) = result_frames.result_transforms(only_left, parent="left_base_link")  # the root is the left base
    assert (t.parent, t.child) == ("left_base_link", "scene_optical_frame")


def test_quaternion_has_nonnegative_w_and_rpy_matches_ros() -> None:
    for seed in range(20):
        T = result_frames.result_transforms(results(seed)["pool_pnp"])[0].T_child_in_parent
        xyz, q, rpy = result_frames.xyz_quat_rpy(T)
        assert q[3] >= 0
        np.testing.assert_allclose(T_from_xyz_rpy(xyz, rpy), T, atol=TOL)


@pytest.mark.parametrize(
    ("parent", "child", "expected"),
    [
        ("/panda_link0", None, "frame name '/panda_link0'"),  # tf2: frame ids cannot start with '/'
        ("", None, "frame name ''"),  # an unset shell variable: refused, not the default root
        ("cam", "cam", "frame 'cam' would be its own parent"),
        (None, "arm1_arm_base", "frame 'arm1_arm_base' would have two parents"),  # the bimanual's right base
    ],
)
def test_frames_tf2_refuses_are_refused(parent: str | None, child: str | None, expected: str) -> None:
    ts = result_frames.result_transforms(results(6)["bimanual"], parent=parent, child=child)
    with pytest.raises(ExocalError, match=re.escape(expected)):
        ros_export.render(ts, "static-tf", "r.json")


def test_bad_frame_name_and_format_are_refused() -> None:
    ts = result_frames.result_transforms(results(5)["pool_pnp"], child="my camera")
    with pytest.raises(ExocalError, match="frame name 'my camera'"):
        ros_export.render(ts, "urdf", "r.json")
    with pytest.raises(ExocalError, match="expected one of static-tf, ros2-launch"):
        ros_export.render(result_frames.result_transforms(results(5)["pool_pnp"]), "tf", "r.json")


def test_load_result_tells_the_formats_apart(tmp_path) -> None:
    for kind, res in results(6).items():
        p = tmp_path / f"{kind}.json"
        p.write_text(res.model_dump_json())
        assert type(result_frames.load_result(p)) is type(res)
    bad = tmp_path / "station.json"
    bad.write_text('{"format": "exocal.station/1"}')
    with pytest.raises(ExocalError, match=r"not an exocal result: format 'exocal\.station/1'"):
        result_frames.load_result(bad)
