"""Text of the files a robot stack loads, from named transforms (``exocal export --to FORMAT``).

Pure functions: transforms in, text out. Numbers are written with 17 significant digits, so a
file read back recomposes the 4x4 to ~1e-15. Quaternions are x, y, z, w; rpy is ROS's
fixed-axis roll (x), pitch (y), yaw (z): ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

* ``static-tf``: one ``ros2 run tf2_ros static_transform_publisher --x .. --qw .. --frame-id ..
  --child-frame-id ..`` line per transform (a shell script).
* ``ros2-launch``: a launch.py with one static_transform_publisher Node per transform.
* ``urdf``: a ``<robot>`` with one ``<joint type="fixed">`` and ``<origin xyz rpy>`` per transform.
* ``easy-handeye``: YAML ``parent``, ``child``, ``translation {x, y, z}``, ``rotation {x, y, z, w}``
  (one YAML document per transform).
* ``json``: :class:`exocal.schema.TransformExport`.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Sequence
from xml.sax.saxutils import quoteattr

from exocal import __version__
from exocal.errors import ExocalError
from exocal.files.result_frames import FrameTransform, xyz_quat_rpy
from exocal.schema import TransformExport, TransformRecord

FORMATS: tuple[str, ...] = ("static-tf", "ros2-launch", "urdf", "easy-handeye", "json")
_FRAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_/-]*$")


def num(v: float) -> str:
    """A float with 17 significant digits (round-trips exactly), never in exponent-free doubt."""
    return format(float(v), ".17g")


def check_frame_name(name: str) -> str:
    if not _FRAME.match(name):
        raise ExocalError(
            f"frame name '{name}': expected letters, digits, '_', '-' and '/' (a ROS frame id), "
            "starting with a letter or '_' (tf2 refuses a leading '/')"
        )
    return name


def check_frames(transforms: Sequence[FrameTransform]) -> None:
    """Every transform's frame names are ROS frame ids, and no frame is its own parent (tf2 refuses both)."""
    children: set[str] = set()
    for t in transforms:
        check_frame_name(t.parent)
        check_frame_name(t.child)
        if t.parent == t.child:
            raise ExocalError(f"frame '{t.child}' would be its own parent: expected --parent and --child to differ")
        if t.child in children:
            raise ExocalError(f"frame '{t.child}' would have two parents: expected a --child that no other frame has")
        children.add(t.child)


def _args(t: FrameTransform) -> list[str]:
    """static_transform_publisher's named arguments (ROS 2 Humble and newer)."""
    xyz, q, _ = xyz_quat_rpy(t.T_child_in_parent)
    out: list[str] = []
    for flag, v in zip(("--x", "--y", "--z", "--qx", "--qy", "--qz", "--qw"), [*xyz, *q], strict=True):
        out += [flag, num(v)]
    return [*out, "--frame-id", t.parent, "--child-frame-id", t.child]


def static_tf(transforms: Sequence[FrameTransform], source: str) -> str:
    lines = [
        "#!/bin/sh",
        f"# exocal {__version__}: from {source}; publishes T_child_in_parent on /tf_static",
    ]
    many = len(transforms) > 1
    for t in transforms:
        cmd = " ".join(["ros2 run tf2_ros static_transform_publisher", *_args(t)])
        lines.append(cmd + (" &" if many else ""))
    if many:
        lines.append("wait")
    return "\n".join(lines) + "\n"


def ros2_launch(transforms: Sequence[FrameTransform], source: str) -> str:
    nodes = []
    for t in transforms:
        args = ", ".join(json.dumps(a) for a in _args(t))
        nodes.append(
            "        Node(\n"
            '            package="tf2_ros",\n'
            '            executable="static_transform_publisher",\n'
            f"            name={json.dumps(f'exocal_{t.parent}_to_{t.child}'.replace('/', '_'))},\n"
            f"            arguments=[{args}],\n"
            "        ),\n"
        )
    return (
        f'"""exocal {__version__}: static transforms from {source} (T_child_in_parent on /tf_static)."""\n\n'
        "from launch import LaunchDescription\n"
        "from launch_ros.actions import Node\n\n\n"
        "def generate_launch_description():\n"
        "    return LaunchDescription([\n" + "".join(nodes) + "    ])\n"
    )


def urdf(transforms: Sequence[FrameTransform], source: str) -> str:
    links = []
    for t in transforms:
        links += [n for n in (t.parent, t.child) if n not in links]
    body = [f"  <!-- exocal {__version__}: from {_comment(source)}; origin = pose of the child in the parent -->"]
    body += [f"  <link name={quoteattr(n)}/>" for n in links]
    for t in transforms:
        xyz, _, rpy = xyz_quat_rpy(t.T_child_in_parent)
        body += [
            f'  <joint name={quoteattr(f"{t.parent}_to_{t.child}".replace("/", "_"))} type="fixed">',
            f"    <parent link={quoteattr(t.parent)}/>",
            f"    <child link={quoteattr(t.child)}/>",
            f'    <origin xyz="{" ".join(num(v) for v in xyz)}" rpy="{" ".join(num(v) for v in rpy)}"/>',
            "  </joint>",
        ]
    return '<?xml version="1.0"?>\n<robot name="exocal_calibration">\n' + "\n".join(body) + "\n</robot>\n"


def _comment(text: str) -> str:
    return text.replace("--", "- -")


def easy_handeye(transforms: Sequence[FrameTransform], source: str) -> str:
    docs = []
    for t in transforms:
        xyz, q, _ = xyz_quat_rpy(t.T_child_in_parent)
        docs.append(
            f"# exocal {__version__}: from {source}; pose of the child in the parent\n"
            f"parent: {json.dumps(t.parent)}\n"
            f"child: {json.dumps(t.child)}\n"
            "translation:\n" + "".join(f"  {k}: {num(v)}\n" for k, v in zip("xyz", xyz, strict=True)) + "rotation:\n"
            "" + "".join(f"  {k}: {num(v)}\n" for k, v in zip("xyzw", q, strict=True))
        )
    return "---\n".join(docs)


def transform_export(transforms: Sequence[FrameTransform], source: str, convention: str) -> TransformExport:
    records = []
    for t in transforms:
        xyz, q, rpy = xyz_quat_rpy(t.T_child_in_parent)
        records.append(
            TransformRecord(
                parent=t.parent,
                child=t.child,
                xyz_m=(float(xyz[0]), float(xyz[1]), float(xyz[2])),
                quat_xyzw=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                rpy_rad=(float(rpy[0]), float(rpy[1]), float(rpy[2])),
            )
        )
    return TransformExport(
        exocal_version=__version__,
        source=source,
        child_convention="link" if convention == "link" else "optical",
        transforms=records,
    )


def render(transforms: Sequence[FrameTransform], fmt: str, source: str, convention: str = "optical") -> str:
    """The text of ``fmt`` (one of :data:`FORMATS`) for ``transforms``."""
    if not transforms:
        raise ExocalError("nothing to export: no transform")
    check_frames(transforms)
    writers: dict[str, Callable[[Sequence[FrameTransform], str], str]] = {
        "static-tf": static_tf,
        "ros2-launch": ros2_launch,
        "urdf": urdf,
        "easy-handeye": easy_handeye,
    }
    if fmt == "json":
        return transform_export(transforms, source, convention).model_dump_json(indent=2) + "\n"
    if fmt not in writers:
        raise ExocalError(f"export format '{fmt}': expected one of {', '.join(FORMATS)}")
    return writers[fmt](transforms, source)
