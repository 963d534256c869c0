"""Robot models for forward kinematics: ``T_hand_in_world`` from joint positions.

The built-in Franka Panda / FR3 use Franka's published modified-DH parameters
(Craig convention, ``T_i = RotX(alpha) TransX(a) RotZ(q) TransZ(d)``); the hand
frame is the flange (0.107 m along link 7's z) turned -45 deg about its z.
The MuJoCo Panda of ``exocal.sim`` is built from this same table, so sim and
real share one source of truth. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.geometry.se3 import Array

#: Franka modified DH: (a [m], d [m], alpha [rad]) for joints 1..7.
PANDA_DH: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
)
PANDA_FLANGE_M = 0.107
PANDA_HAND_YAW_RAD = -np.pi / 4

PANDA_LIMITS_RAD = (
    (-2.8973, 2.8973),
    (-1.7628, 1.7628),
    (-2.8973, 2.8973),
    (-3.0718, -0.0698),
    (-2.8973, 2.8973),
    (-0.0175, 3.7525),
    (-2.8973, 2.8973),
)
FR3_LIMITS_RAD = (
    (-2.7437, 2.7437),
    (-1.7837, 1.7837),
    (-2.9007, 2.9007),
    (-3.0421, -0.1518),
    (-2.8065, 2.8065),
    (0.5445, 4.5169),
    (-3.0159, 3.0159),
)


class RobotModel(Protocol):
    """What exocal needs of a robot: joint names and limits, and FK to the hand."""

    @property
    def name(self) -> str: ...

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def lower_rad(self) -> Array:
        """(n,) lower joint limits [rad]."""
        ...

    @property
    def upper_rad(self) -> Array:
        """(n,) upper joint limits [rad]."""
        ...

    def T_hand_in_world(self, q_rad: ArrayLike) -> Array:
        """(4, 4) pose of the hand in the robot base (world) for (n,) joints [rad]."""
        ...


def dh_link(a_m: float, d_m: float, alpha_rad: float, theta_rad: float) -> Array:
    """Modified-DH (Craig) link transform ``RotX(alpha) TransX(a) RotZ(theta) TransZ(d)``."""
    ca, sa = np.cos(alpha_rad), np.sin(alpha_rad)
    ct, st = np.cos(theta_rad), np.sin(theta_rad)
    return np.array(
        [
            [ct, -st, 0.0, a_m],
            [st * ca, ct * ca, -sa, -d_m * sa],
            [st * sa, ct * sa, ca, d_m * ca],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


@dataclass(frozen=True)
class DHArm:
    """A serial arm given by a modified-DH table and a fixed hand transform."""

    name: str
    joint_names: tuple[str, ...]
    dh: tuple[tuple[float, float, float], ...]
    limits_rad: tuple[tuple[float, float], ...]
    T_hand_in_last: Array

    @property
    def lower_rad(self) -> Array:
        return np.array([lo for lo, _ in self.limits_rad])

    @property
    def upper_rad(self) -> Array:
        return np.array([hi for _, hi in self.limits_rad])

    def link_poses(self, q_rad: ArrayLike) -> list[Array]:
        """(4, 4) poses of links 1..n in the base frame."""
        q = check_joint_count(self, q_rad)
        T = np.eye(4)
        out = []
        for (a, d, alpha), qi in zip(self.dh, q, strict=True):
            T = T @ dh_link(a, d, alpha, qi)
            out.append(T)
        return out

    def T_hand_in_world(self, q_rad: ArrayLike) -> Array:
        return self.link_poses(q_rad)[-1] @ self.T_hand_in_last


def panda(prefix: str = "panda", limits: tuple[tuple[float, float], ...] = PANDA_LIMITS_RAD) -> DHArm:
    T_flange = se3.make_T(np.eye(3), [0.0, 0.0, PANDA_FLANGE_M])
    T_hand = T_flange @ se3.make_T(se3.rpy_to_R([0.0, 0.0, PANDA_HAND_YAW_RAD]), np.zeros(3))
    return DHArm(
        name=prefix,
        joint_names=tuple(f"{prefix}_joint{i}" for i in range(1, 8)),
        dh=PANDA_DH,
        limits_rad=limits,
        T_hand_in_last=T_hand,
    )


ROBOT_MODELS = {"panda": lambda: panda("panda"), "fr3": lambda: panda("fr3", FR3_LIMITS_RAD)}


def get_robot_model(name: str) -> DHArm:
    if name not in ROBOT_MODELS:
        raise ExocalError(
            f"unknown robot model '{name}': expected one of {', '.join(ROBOT_MODELS)} "
            "(or any MJCF: `robot_xml` with its `hand_body`)"
        )
    return ROBOT_MODELS[name]()


def check_joint_count(model: RobotModel, q_rad: ArrayLike, where: str = "joint positions") -> Array:
    q = np.asarray(q_rad, dtype=np.float64).reshape(-1)
    n = len(model.joint_names)
    if len(q) != n:
        raise ExocalError(
            f"{where}: expected {n} joints for {model.name} ({', '.join(model.joint_names)}), got {len(q)}"
        )
    return q


def check_joint_limits(model: RobotModel, q_rad: ArrayLike, where: str = "joint positions") -> Array:
    """Refuse joints outside the model's limits, naming the joint and the limit."""
    q = check_joint_count(model, q_rad, where)
    for i, (qi, lo, hi) in enumerate(zip(q, model.lower_rad, model.upper_rad, strict=True)):
        if not lo <= qi <= hi:
            raise ExocalError(
                f"{where}: {model.joint_names[i]} = {qi:.4f} rad is outside its limits [{lo:.4f}, {hi:.4f}] rad"
            )
    return q


def _suffixes(names: Sequence[str]) -> list[str]:
    """The names without the prefix they all share up to its last '_' (``panda_joint1`` -> ``joint1``)."""
    common = names[0] if len(names) > 1 else ""
    for n in names[1:]:
        while not n.startswith(common):
            common = common[:-1]
    cut = common.rfind("_") + 1
    return [n[cut:] for n in names]


def joint_order(listed: Sequence[str], model: RobotModel, where: str = "") -> list[int]:
    """Where each of the model's joints is in a list naming ``listed`` joints: ``q_model = q_listed[order]``.

    The names match as they are, or without the robot prefix they share (a Panda list's ``panda_joint1..7`` names
    an FR3's ``fr3_joint1..7``), in any order; a list naming other joints is refused, naming both sets."""
    want = list(model.joint_names)
    for ours, theirs in ((want, list(listed)), (_suffixes(want), _suffixes(list(listed)))):
        if ours is not want and not all(any(c.isalpha() for c in n) for n in [*ours, *theirs]):
            continue  # a bare number left (elbow_1 / wrist_1): the stripped part named the joints, not a robot
        if len(set(theirs)) == len(theirs) and sorted(theirs) == sorted(ours):
            return [theirs.index(n) for n in ours]
    raise ExocalError(
        f"{f'{where}: ' if where else ''}joint_names {list(listed)} do not name the joints of {model.name}: expected "
        f"{', '.join(want)} (in any order)"
    )


def in_model_order(
    poses: Sequence[Sequence[float]], listed: Sequence[str], model: RobotModel, where: str = ""
) -> list[list[float]]:
    """Each of ``poses`` (m, n) [rad], listed in the order of the joint names ``listed``, in ``model``'s joint order
    (:func:`joint_order`); a vector of another length is left as it is, for the joint-count check to name."""
    order = joint_order(listed, model, where)
    return [[q[k] for k in order] if len(q) == len(order) else list(q) for q in poses]
