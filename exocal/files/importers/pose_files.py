"""Robot pose files of other tools: a 4x4 matrix, x y z + quaternion, or joint positions.

Read from JSON, YAML or plain text (numbers separated by spaces, commas or new lines). A pose
is the robot hand's (tool flange's) pose in the robot base, ``T_hand_in_world``, in metres unless
``position_scale`` says otherwise; joint positions are in radians.

Layouts understood (``pose_format="auto"`` picks by shape; a bare list of 7 numbers is ambiguous
between x y z + quaternion and 7 joints, so it needs ``pose_format`` or ``quat_order``):

* 16 numbers (row-major) or a nested 4x4 (or 3x4) list: the homogeneous matrix;
* a mapping with ``x y z qx qy qz qw`` (industrial_calibration), or ``position`` {x, y, z} and
  ``orientation`` {x, y, z, w} (ROS geometry_msgs/Pose), optionally under a ``pose`` key;
* a mapping with ``matrix`` / ``T`` / ``T_hand_in_world``: a matrix as above;
* a mapping with ``joint_positions`` / ``joints`` / ``q``: joint positions;
* 7 numbers x y z + quaternion in ``quat_order`` (``xyzw`` or ``wxyz``).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exocal.errors import InputFileError
from exocal.geometry import se3
from exocal.geometry.se3 import Array

QUAT_ORDERS = ("xyzw", "wxyz")
POSE_FORMATS = ("auto", "matrix", "xyz-quat", "joints")
POSE_SUFFIXES = (".json", ".yaml", ".yml", ".txt")
#: A quaternion whose norm is further than this from 1 is refused (it is normalised otherwise).
UNIT_QUAT_TOL = 1e-3
#: A matrix whose rotation is further than this from orthonormal (max |R^T R - I|) is refused.
ROTATION_TOL = 1e-4

_MATRIX_KEYS = ("matrix", "T", "T_hand_in_world")
_JOINT_KEYS = ("joint_positions", "joints", "q")
_LAYOUTS = (
    "16 numbers or a 4x4 list (matrix), x y z qx qy qz qw keys, position + orientation, "
    "a 'matrix' / 'joint_positions' key, or 7 numbers x y z + quaternion"
)


@dataclass(frozen=True)
class Pose:
    """One frame's robot pose: the hand's pose in the base, or joint positions (one of them)."""

    T_hand_in_world: Array | None = None  # (4, 4) [m]
    joint_positions: Array | None = None  # (J,) [rad]


def read_pose_data(path: Path) -> Any:
    """The parsed content of a pose file (JSON, YAML or whitespace/comma-separated text)."""
    if not path.is_file():
        raise InputFileError(path, "pose file not found")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(path, f"cannot read pose file: {exc}") from exc
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputFileError(path, f"invalid JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from exc
    if suffix in (".yaml", ".yml"):
        return load_yaml_text(text, path)
    return _numbers_from_text(text, path)


def load_yaml_text(text: str, path: Path) -> Any:
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1} column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise InputFileError(path, f"invalid YAML{where}: {problem}") from exc


def _numbers_from_text(text: str, path: Path) -> list[float]:
    tokens = [t for t in re.split(r"[\s,;\[\]]+", text) if t and not t.startswith("#")]
    try:
        return [float(t) for t in tokens]
    except ValueError:
        bad = next(t for t in tokens if not _is_number(t))
        raise InputFileError(path, f"expected numbers only, found '{bad[:20]}'") from None


def _is_number(t: str) -> bool:
    try:
        float(t)
    except ValueError:
        return False
    return True


def parse_pose(
    data: Any,
    path: Path,
    pose_format: str = "auto",
    quat_order: str | None = None,
    position_scale: float = 1.0,
) -> Pose:
    """Interpret parsed pose-file content; errors name ``path`` and what was expected."""
    if pose_format not in POSE_FORMATS:
        raise InputFileError(path, f"`pose_format` '{pose_format}': expected one of {', '.join(POSE_FORMATS)}")
    if quat_order is not None and quat_order not in QUAT_ORDERS:
        raise InputFileError(path, f"`quat_order` '{quat_order}': expected one of {', '.join(QUAT_ORDERS)}")
    if isinstance(data, dict):
        return _from_mapping(data, path, pose_format, quat_order, position_scale)
    if isinstance(data, list | tuple):
        return _from_numbers(_flatten(data, path), path, pose_format, quat_order, position_scale)
    raise InputFileError(path, f"expected a pose ({_LAYOUTS}), found {type(data).__name__}")


def _flatten(data: Any, path: Path) -> list[float]:
    flat = np.asarray(data, dtype=object).ravel().tolist() if data else []
    if any(isinstance(v, list | tuple | dict) for v in flat):  # ragged nesting
        raise InputFileError(path, f"expected a flat or rectangular list of numbers ({_LAYOUTS})")
    try:
        return [float(v) for v in flat]
    except (TypeError, ValueError):
        raise InputFileError(path, f"expected numbers, found {flat[:4]}...") from None


def _from_mapping(d: dict, path: Path, pose_format: str, quat_order: str | None, scale: float) -> Pose:
    if "pose" in d and isinstance(d["pose"], dict | list):
        d = d["pose"] if isinstance(d["pose"], dict) else {"matrix": d["pose"]}
    if all(k in d for k in ("x", "y", "z", "qx", "qy", "qz", "qw")):
        xyz = [_num(d, k, path) for k in ("x", "y", "z")]
        return _from_xyz_quat(xyz, [_num(d, k, path) for k in ("qx", "qy", "qz", "qw")], path, scale)
    if isinstance(d.get("position"), dict) and isinstance(d.get("orientation"), dict):
        p, o = d["position"], d["orientation"]
        xyz = [_num(p, k, path, "position.") for k in ("x", "y", "z")]
        return _from_xyz_quat(xyz, [_num(o, k, path, "orientation.") for k in ("x", "y", "z", "w")], path, scale)
    for key in _MATRIX_KEYS:
        if key in d:
            return _from_numbers(_flatten(d[key], path), path, "matrix", quat_order, scale)
    for key in _JOINT_KEYS:
        if key in d:
            return _from_numbers(_flatten(d[key], path), path, "joints", quat_order, scale)
    raise InputFileError(path, f"unrecognised pose keys {sorted(d)[:8]}: expected {_LAYOUTS}")


def _num(d: dict, key: str, path: Path, prefix: str = "") -> float:
    try:
        return float(d[key])
    except (KeyError, TypeError, ValueError):
        raise InputFileError(path, f"field '{prefix}{key}': expected a number, found {d.get(key)!r}") from None


def _from_numbers(v: list[float], path: Path, pose_format: str, quat_order: str | None, scale: float) -> Pose:
    n = len(v)
    if pose_format == "joints":
        if n == 0:
            raise InputFileError(path, "expected joint positions [rad], found an empty list")
        return Pose(joint_positions=np.asarray(v, dtype=np.float64))
    if pose_format in ("auto", "matrix") and n in (12, 16):
        return Pose(T_hand_in_world=_matrix(v, path, scale))
    if pose_format == "matrix":
        raise InputFileError(path, f"expected a 4x4 matrix (16 numbers, row-major), found {n} numbers")
    if n == 7 and (pose_format == "xyz-quat" or quat_order is not None):
        if quat_order is None:
            raise InputFileError(
                path, "7 numbers x y z + quaternion: state the quaternion order, `quat_order` xyzw or wxyz"
            )
        q = v[3:] if quat_order == "xyzw" else [*v[4:], v[3]]
        return _from_xyz_quat(v[:3], q, path, scale)
    if n == 7:
        raise InputFileError(
            path,
            "7 numbers are either x y z + quaternion or 7 joint positions: state `quat_order` (xyzw or wxyz) "
            "or `pose_format` joints",
        )
    raise InputFileError(path, f"expected {_LAYOUTS}; found {n} numbers")


def _from_xyz_quat(xyz: list[float], q_xyzw: list[float], path: Path, scale: float) -> Pose:
    q = np.asarray(q_xyzw, dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if not np.isfinite(norm) or abs(norm - 1.0) > UNIT_QUAT_TOL:
        raise InputFileError(
            path,
            f"quaternion (x, y, z, w) = {np.round(q, 6).tolist()} is not unit length: norm {norm:.6f} "
            f"(off by {abs(norm - 1.0):.2e}; expected within {UNIT_QUAT_TOL:g})",
        )
    q_wxyz = np.roll(q / norm, 1)  # (x, y, z, w) -> (w, x, y, z)
    return Pose(T_hand_in_world=se3.make_T(se3.quat_wxyz_to_R(q_wxyz), np.asarray(xyz, dtype=np.float64) * scale))


def _matrix(v: list[float], path: Path, scale: float) -> Array:
    M = np.asarray(v, dtype=np.float64).reshape(-1, 4)
    if len(M) == 3:
        M = np.vstack([M, [0.0, 0.0, 0.0, 1.0]])
    if not np.all(np.isfinite(M)):
        raise InputFileError(path, "matrix holds NaN or infinite values")
    if not np.allclose(M[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise InputFileError(path, f"matrix last row is {M[3].tolist()}: expected [0, 0, 0, 1] (row-major 4x4)")
    R = M[:3, :3]
    off = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if off > ROTATION_TOL or np.linalg.det(R) <= 0:
        raise InputFileError(
            path,
            f"matrix rotation is not a rotation: max |R^T R - I| = {off:.2e}, det {np.linalg.det(R):.4f} "
            f"(expected orthonormal within {ROTATION_TOL:g}, det +1; a column-major or transposed file?)",
        )
    U, _, Vt = np.linalg.svd(R)
    return se3.make_T(U @ Vt, M[:3, 3] * scale)
