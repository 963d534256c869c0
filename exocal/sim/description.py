"""Forward kinematics of any serial arm from a robot description (URDF or MJCF) through MuJoCo.

:class:`DescriptionArm` is a :class:`~exocal.geometry.kinematics.RobotModel`: its joints are
the hinge/slide joints on the kinematic chain from ``base_link`` to ``hand_link`` (in chain
order, so finger joints and other branches are left out), its limits those of the file
(unlimited joints get +-inf), and ``T_hand_in_world`` is the pose of ``hand_link`` in
``base_link`` (the robot base is exocal's world). MuJoCo parses URDF and MJCF alike; fixed
joints are kept as bodies (no static fusing) so every URDF link can be named. Only the
kinematic tree is used: geoms and meshes are dropped before compiling, so mesh files a
URDF points at (``package://...``) need not exist. mujoco is imported lazily.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import ExocalError, InputFileError
from exocal.geometry import kinematics, se3
from exocal.geometry.se3 import Array

#: The description file formats MuJoCo loads, by suffix.
DESCRIPTION_SUFFIXES = (".urdf", ".xml", ".mjcf")


def load_spec(path: Path | str) -> Any:
    """An ``mujoco.MjSpec`` of a URDF or MJCF file, with static bodies kept (not fused)."""
    import mujoco

    p = Path(path)
    if not p.is_file():
        raise InputFileError(p, "robot description not found (expected a URDF or MJCF file)")
    if p.suffix.lower() not in DESCRIPTION_SUFFIXES:
        raise InputFileError(p, f"expected a robot description ending in {', '.join(DESCRIPTION_SUFFIXES)}")
    try:
        spec = mujoco.MjSpec.from_file(str(p))
    except (ValueError, OSError) as exc:
        raise InputFileError(p, f"cannot load the robot description: {str(exc).splitlines()[0]}") from exc
    spec.compiler.fusestatic = False
    return spec


def _strip_geometry(spec: Any) -> None:
    """Drop geoms, meshes, actuators and sensors (FK needs the tree only); give bodies a unit inertia."""
    for collection in (spec.sensors, spec.actuators, spec.tendons, spec.equalities, spec.excludes, spec.pairs):
        for el in list(collection):
            spec.delete(el)
    for g in list(spec.geoms):
        spec.delete(g)
    for m in list(spec.meshes):
        spec.delete(m)
    for b in spec.bodies:
        if b.name == "world" or b is spec.worldbody:
            continue
        b.explicitinertial = True
        b.mass = 1.0
        b.inertia = [0.01, 0.01, 0.01]
        b.fullinertia = [np.nan] * 6
        b.ipos = [0.0, 0.0, 0.0]
        b.iquat = [1.0, 0.0, 0.0, 0.0]


class DescriptionArm:
    """A RobotModel from a description file: FK of ``hand_link`` in ``base_link``."""

    def __init__(self, path: Path | str, base_link: str, hand_link: str) -> None:
        import mujoco

        self.path = Path(path)
        self.base_link, self.hand_link = base_link, hand_link
        spec = load_spec(self.path)
        names = [b.name for b in spec.bodies if b.name]
        for role, link in (("base_link", base_link), ("hand_link", hand_link)):
            if link not in names and not (role == "base_link" and link == "world"):
                raise InputFileError(self.path, f"`{role}`: no link '{link}'; links: {', '.join(names)}")
        _strip_geometry(spec)
        try:
            self._m: Any = spec.compile()
        except ValueError as exc:
            raise InputFileError(self.path, f"cannot compile the robot description: {exc}") from exc
        self._d: Any = mujoco.MjData(self._m)
        self._base_id = mujoco.mj_name2id(self._m, mujoco.mjtObj.mjOBJ_BODY, base_link)
        self._hand_id = mujoco.mj_name2id(self._m, mujoco.mjtObj.mjOBJ_BODY, hand_link)
        joints = self._chain_joints(mujoco)
        if not joints:
            raise InputFileError(self.path, f"no moving joints between '{base_link}' and '{hand_link}'")
        self._joint_ids = joints
        self._joint_names = tuple(self._m.joint(j).name for j in joints)
        self._qpos_adr = np.array([self._m.jnt_qposadr[j] for j in joints])
        limited = np.array([bool(self._m.jnt_limited[j]) for j in joints])
        rng = np.array([self._m.jnt_range[j] for j in joints], dtype=np.float64).reshape(-1, 2)
        self._lower = np.where(limited, rng[:, 0], -np.inf)
        self._upper = np.where(limited, rng[:, 1], np.inf)

    def _chain_joints(self, mujoco: Any) -> list[int]:
        """Hinge/slide joints of the bodies from base (exclusive) to hand (inclusive), base first."""
        chain = []
        b = self._hand_id
        while b != self._base_id:
            if b <= 0:
                raise InputFileError(
                    self.path, f"`hand_link` '{self.hand_link}' is not below `base_link` '{self.base_link}' in the tree"
                )
            chain.append(b)
            b = int(self._m.body_parentid[b])
        chain.reverse()
        moving = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        out = []
        for body in chain:
            for j in range(self._m.njnt):
                if int(self._m.jnt_bodyid[j]) != body:
                    continue
                if int(self._m.jnt_type[j]) not in moving:
                    raise InputFileError(
                        self.path, f"joint '{self._m.joint(j).name}' is not a hinge or slide; expected a serial arm"
                    )
                out.append(j)
        return out

    @property
    def name(self) -> str:
        return f"description:{self.path.name}"

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._joint_names

    @property
    def lower_rad(self) -> Array:
        """(n,) lower joint limits [rad] (or [m] for slide joints); -inf when unlimited."""
        return self._lower.copy()

    @property
    def upper_rad(self) -> Array:
        """(n,) upper joint limits [rad] (or [m] for slide joints); +inf when unlimited."""
        return self._upper.copy()

    def _body_T(self, body_id: int) -> Array:
        return se3.make_T(self._d.xmat[body_id].reshape(3, 3), self._d.xpos[body_id])

    def T_hand_in_world(self, q_rad: ArrayLike) -> Array:
        """(4, 4) pose of ``hand_link`` in ``base_link`` for (n,) joints [rad] (other joints at their zero)."""
        import mujoco

        q = kinematics.check_joint_count(self, q_rad)
        if not np.all(np.isfinite(q)):
            raise ExocalError(f"joint positions: expected finite numbers, got {q.tolist()}")
        self._d.qpos[:] = self._m.qpos0
        self._d.qpos[self._qpos_adr] = q
        mujoco.mj_kinematics(self._m, self._d)
        return se3.invert(self._body_T(self._base_id)) @ self._body_T(self._hand_id)
