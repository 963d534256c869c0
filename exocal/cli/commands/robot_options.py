"""Which robot model: a built-in one (``--robot panda|fr3``) or a description file (``--urdf``).

Shared by ``drive-poses``, ``capture`` and ``solve``: ``--urdf FILE`` (alias ``--robot-xml``, a
URDF or an MJCF, loaded by MuJoCo) with ``--base-link`` and ``--hand-link`` gives FK for any
serial arm; a capture records the file and the links in ``capture.json`` (``robot.description``,
``robot.base_link``, ``robot.hand_link``) so ``solve`` recomputes FK from ``joint_positions``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from exocal.errors import ExocalError, InputFileError
from exocal.geometry import kinematics
from exocal.schema import CaptureManifest
from exocal.schema import json_io as io

Urdf = Annotated[
    Path | None,
    typer.Option(
        "--urdf",
        "--robot-xml",
        help="Robot description (URDF or MJCF) for FK of any serial arm; needs --base-link and --hand-link.",
    ),
]
BaseLink = Annotated[str | None, typer.Option("--base-link", help="[--urdf] Link of the robot base (the world).")]
HandLink = Annotated[str | None, typer.Option("--hand-link", help="[--urdf] Link of the hand (carries the board).")]


def description_model(path: Path, base_link: str | None, hand_link: str | None) -> Any:
    """A DescriptionArm (MuJoCo, imported lazily) for ``--urdf``; both links are required."""
    missing = [flag for flag, v in (("--base-link", base_link), ("--hand-link", hand_link)) if not v]
    if missing:
        raise ExocalError(f"--urdf {path} needs {' and '.join(missing)} (the links between which FK is computed)")
    from exocal.sim.description import DescriptionArm

    assert base_link is not None and hand_link is not None
    return DescriptionArm(path, base_link, hand_link)


def resolve_robot(
    robot: str | None, urdf: Path | None, base_link: str | None, hand_link: str | None, default: str = "panda"
) -> Any:
    """The RobotModel the options name: ``--urdf`` (a description) or ``--robot`` (built-in), else ``default``."""
    if urdf is None:
        if base_link or hand_link:
            raise ExocalError("--base-link / --hand-link need --urdf FILE (a URDF or MJCF robot description)")
        return kinematics.get_robot_model(robot or default)
    if robot is not None:
        raise ExocalError(f"--robot {robot} and --urdf {urdf} exclude each other: name one robot model")
    return description_model(urdf, base_link, hand_link)


def description_fields(model: Any) -> dict[str, str]:
    """capture.json ``robot`` fields naming a description model's file and links ({} for built-in models)."""
    path = getattr(model, "path", None)
    if path is None:
        return {}
    return {"description": str(Path(path).resolve()), "base_link": model.base_link, "hand_link": model.hand_link}


def manifest_robot(folder: Path, urdf: Path | None = None) -> Any:
    """The description model a capture's ``robot.description`` names (``urdf`` overrides the file), or None."""
    mpath = Path(folder) / "capture.json"
    if not mpath.is_file():
        return None  # load_capture reports the missing file
    manifest = io.load_model(CaptureManifest, mpath)
    r = manifest.robot
    if r is None or (r.description is None and urdf is None):
        return None
    if r.base_link is None or r.hand_link is None:
        raise InputFileError(mpath, "field 'robot': a description needs base_link and hand_link")
    path = Path(urdf) if urdf is not None else Path(r.description or "")
    if not path.is_absolute() and urdf is None:
        path = Path(folder) / path
    model = description_model(path, r.base_link, r.hand_link)
    if r.joint_names is not None and list(r.joint_names) != list(model.joint_names):
        raise InputFileError(
            mpath, f"field 'robot.joint_names': {r.joint_names} do not match {path}: {list(model.joint_names)}"
        )
    return model


PoseSource = Annotated[
    str,
    typer.Option(
        "--pose-source",
        help="Hand poses: joints (FK of the measured joints) | tf:PARENT:CHILD (the robot's /tf tree, "
        "taken when still and within --stale-s of the frame).",
    ),
]


def parse_pose_source(text: str) -> tuple[str, str] | None:
    """None for ``joints``; (parent, child) frame ids for ``tf:PARENT:CHILD``."""
    t = text.strip()
    if t in ("joints", "fk"):
        return None
    kind, _, rest = t.partition(":")
    parent, _, child = rest.partition(":")
    if kind != "tf" or not parent.strip() or not child.strip() or ":" in child:
        raise ExocalError(f"--pose-source '{text}': expected joints or tf:PARENT:CHILD (e.g. tf:world:panda_hand)")
    return parent.strip(), child.strip()


def pose_source_fields(frames: tuple[str, str] | None) -> dict[str, str]:
    """capture.json ``robot`` fields saying where ``T_hand_in_world`` came from."""
    if frames is None:
        return {"pose_source": "fk"}
    return {"pose_source": "tf", "tf_parent_frame": frames[0], "tf_child_frame": frames[1]}
