"""A small TF buffer: the latest transform of each frame in its parent, and lookups along the tree.

Like ROS tf2, every frame has at most one parent; an edge is ``T_child_in_parent`` with the
sender's header stamp (seconds, the robot's clock; ``None`` for static transforms, which never
age). :meth:`TfTree.lookup` composes the chain between any two connected frames (up from the
source to the common ancestor and down again) and returns the pose with the OLDEST stamp on that
chain (the time the whole chain is known to be valid at; ``None`` when the chain is all static).
Only the latest value of each edge is kept (no interpolation): exocal reads poses of an arm that
holds still. Pure numpy; no ROS.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.geometry.se3 import Array


@dataclass(frozen=True)
class StampedTransform:
    """``T_child_in_parent`` (4, 4) [m]; ``stamp_s`` the sender's stamp [s] or None (static)."""

    parent: str
    child: str
    T_child_in_parent: Array
    stamp_s: float | None


@dataclass(frozen=True)
class TfLookup:
    """``T_child_in_parent`` (4, 4) [m] through ``chain`` (frame names, parent to child), oldest stamp [s]."""

    T_child_in_parent: Array
    stamp_s: float | None
    chain: tuple[str, ...]


def strip_frame(name: str) -> str:
    """ROS 1 frame ids may carry a leading '/': '/base_link' and 'base_link' are one frame."""
    return name.strip().lstrip("/")


def transform_from_xyz_quat_xyzw(xyz_m: ArrayLike, quat_xyzw: ArrayLike) -> Array:
    """(4, 4) from a translation (3,) [m] and a ROS (geometry_msgs) quaternion in xyzw order (normalised here)."""
    q = np.asarray(quat_xyzw, dtype=np.float64).reshape(4)
    n = float(np.linalg.norm(q))
    if not np.isfinite(n) or n < 1e-9:
        raise ExocalError(f"transform rotation: expected a unit quaternion (x, y, z, w), got {q.tolist()}")
    t = np.asarray(xyz_m, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(t)):
        raise ExocalError(f"transform translation: expected finite numbers [m], got {t.tolist()}")
    x, y, z, w = q / n
    return se3.make_T(se3.quat_wxyz_to_R([w, x, y, z]), t)


class TfTree:
    """Latest edges of a TF tree; :meth:`set` adds or replaces one, :meth:`lookup` composes a chain."""

    def __init__(self) -> None:
        self._edges: dict[str, StampedTransform] = {}  # child -> edge to its parent

    @property
    def frames(self) -> set[str]:
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def set(self, tf: StampedTransform) -> None:
        """Add or replace the edge of ``tf.child``; refuses an edge that would close a loop."""
        parent, child = strip_frame(tf.parent), strip_frame(tf.child)
        if not parent or not child or parent == child:
            raise ExocalError(f"transform '{tf.parent}' -> '{tf.child}': expected two different, non-empty frame ids")
        f = parent
        while f in self._edges:  # walking up from the new parent must not reach the child
            f = self._edges[f].parent
            if f == child:
                raise ExocalError(f"transform '{parent}' -> '{child}' would close a loop in the TF tree")
        self._edges[child] = StampedTransform(parent, child, np.asarray(tf.T_child_in_parent, np.float64), tf.stamp_s)

    def set_all(self, tfs: Iterable[StampedTransform]) -> None:
        for tf in tfs:
            self.set(tf)

    def _path_to_root(self, frame: str) -> list[str]:
        path = [frame]
        while path[-1] in self._edges:
            path.append(self._edges[path[-1]].parent)
        return path

    def lookup(self, parent: str, child: str) -> TfLookup:
        """``T_child_in_parent`` composed along the tree, with the oldest stamp on the chain."""
        parent, child = strip_frame(parent), strip_frame(child)
        known = self.frames
        for role, name in (("parent", parent), ("child", child)):
            if name not in known:
                listed = ", ".join(sorted(known)) or "none yet"
                raise ExocalError(f"TF lookup {role} frame '{name}' is unknown; frames: {listed}")
        up_child = self._path_to_root(child)
        up_parent = self._path_to_root(parent)
        common = next((f for f in up_child if f in set(up_parent)), None)
        if common is None:
            raise ExocalError(
                f"TF frames '{parent}' (root '{up_parent[-1]}') and '{child}' (root '{up_child[-1]}') are not connected"
            )
        stamps: list[float] = []

        def in_common(path: list[str]) -> Array:
            """T_path[0]_in_common."""
            T = np.eye(4)
            for f in path[: path.index(common)]:
                e = self._edges[f]
                T = e.T_child_in_parent @ T
                if e.stamp_s is not None:
                    stamps.append(e.stamp_s)
            return T

        T_child_in_common = in_common(up_child)
        T_parent_in_common = in_common(up_parent)
        down = up_child[: up_child.index(common)]
        chain = (*up_parent[: up_parent.index(common) + 1], *reversed(down))
        return TfLookup(se3.invert(T_parent_in_common) @ T_child_in_common, min(stamps) if stamps else None, chain)


def pose_spread(Ts: Iterable[ArrayLike]) -> tuple[float, float]:
    """Largest (translation [m], rotation [rad]) deviation of the poses from the first one."""
    poses: list[Array] = [np.asarray(T, dtype=np.float64) for T in Ts]
    if not poses:
        return 0.0, 0.0
    T0_inv = se3.invert(poses[0])
    dt = max(float(np.linalg.norm(T[:3, 3] - poses[0][:3, 3])) for T in poses)
    dr = max(se3.rotation_angle_rad((T0_inv @ T)[:3, :3]) for T in poses)
    return dt, dr
