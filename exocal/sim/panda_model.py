"""A Franka Panda built in code (``mujoco.MjSpec``) from the DH table of exocal.kinematics.

Body ``panda_link{i}`` is DH frame i (modified DH, Craig): its pose in the
parent is ``RotX(alpha) TransX(a) TransZ(d)`` and its hinge joint
``panda_joint{i}`` turns about its own z, which reproduces
``RotX(alpha) TransX(a) RotZ(q) TransZ(d)`` exactly (RotZ and TransZ commute).
The ``hand`` body is 0.107 m along link 7's z, turned -45 deg about it. So the
MuJoCo FK is kinematics.panda() by construction (and by test).

Visuals are capsules and cylinders: white links, dark joint housings, a
simple parallel gripper. Visual geoms do not collide (contype 0).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from exocal.geometry import conventions, kinematics
from exocal.geometry.se3 import Array

WHITE = [0.93, 0.93, 0.92, 1.0]
DARK = [0.16, 0.16, 0.17, 1.0]
GREY = [0.45, 0.46, 0.48, 1.0]
HAND_BODY = "hand"
LINK_RADIUS_M = 0.06


def dh_fixed_T(a_m: float, d_m: float, alpha_rad: float) -> Array:
    """(4, 4) ``RotX(alpha) TransX(a) TransZ(d)``: DH frame i in frame i-1 at q_i = 0."""
    return kinematics.dh_link(a_m, d_m, alpha_rad, 0.0)


def set_pose(element: Any, T_in_parent: Array) -> None:
    element.pos = np.asarray(T_in_parent[:3, 3], dtype=np.float64)
    element.quat = conventions.mj_quat_wxyz_from_R(T_in_parent[:3, :3])


def _visual(body: Any, kind: str, rgba: list[float], **kw: Any) -> Any:
    g = body.add_geom()
    g.type = {
        "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
        "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
        "box": mujoco.mjtGeom.mjGEOM_BOX,
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    }[kind]
    g.rgba = rgba
    g.contype = 0
    g.conaffinity = 0
    g.mass = 0.5
    for key, value in kw.items():
        setattr(g, key, value)
    return g


def _segment(
    body: Any, p0: np.ndarray, p1: np.ndarray, radius: float, rgba: list[float], kind: str = "capsule"
) -> None:
    if np.linalg.norm(np.asarray(p1) - np.asarray(p0)) < 1e-6:
        return
    size = [radius, 0.0, 0.0]
    _visual(body, kind, rgba, fromto=np.concatenate([p0, p1]), size=size)


def _housing(body: Any, half_len: float, radius: float = LINK_RADIUS_M) -> None:
    """Dark joint housing: a cylinder on the body's own z (the joint axis)."""
    _segment(body, np.array([0.0, 0.0, -half_len]), np.array([0.0, 0.0, half_len]), radius, DARK, "cylinder")


def next_origin(i: int) -> np.ndarray:
    """(3,) [m] origin of DH frame i+2 in frame i+1 (0-based link index i), i.e. where link i+1 ends."""
    a, d, alpha = kinematics.PANDA_DH[i + 1]
    return dh_fixed_T(a, d, alpha)[:3, 3]


def build_panda_spec(prefix: str = "panda") -> tuple[mujoco.MjSpec, tuple[str, ...]]:
    """A new ``MjSpec`` holding only the Panda (base at the world origin); returns (spec, joint names)."""
    arm = kinematics.panda(prefix)
    spec = mujoco.MjSpec()
    spec.modelname = f"{prefix}_exocal"
    spec.compiler.degree = False
    link0 = spec.worldbody.add_body()
    link0.name = f"{prefix}_link0"
    _segment(link0, np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.05]), 0.11, DARK, "cylinder")
    _segment(link0, np.array([0.0, 0.0, 0.05]), np.array([0.0, 0.0, 0.2]), 0.075, WHITE, "cylinder")
    _segment(link0, np.array([-0.09, 0.0, 0.03]), np.array([0.0, 0.0, 0.03]), 0.09, WHITE, "cylinder")
    parent = link0
    for i, ((a, d, alpha), (lo, hi)) in enumerate(zip(arm.dh, arm.limits_rad, strict=True)):
        body = parent.add_body()
        body.name = f"{prefix}_link{i + 1}"
        set_pose(body, dh_fixed_T(a, d, alpha))
        j = body.add_joint()
        j.name = arm.joint_names[i]
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = [0.0, 0.0, 1.0]
        j.range = [lo, hi]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.damping = [1.0, 0.0, 0.0]
        _link_visuals(body, i)
        parent = body
    hand = parent.add_body()
    hand.name = HAND_BODY
    set_pose(hand, arm.T_hand_in_last)
    _hand_visuals(hand)
    return spec, arm.joint_names


def _link_visuals(body: Any, i: int) -> None:
    """Visuals of link i+1 in its own DH frame (0-based index i)."""
    if i == 0:  # shoulder: column down to the base, housing of joint 2 across
        _segment(body, np.array([0.0, 0.0, -0.15]), np.array([0.0, 0.0, -0.03]), LINK_RADIUS_M, WHITE)
        _segment(body, np.array([0.0, -0.07, 0.0]), np.array([0.0, 0.07, 0.0]), LINK_RADIUS_M, DARK, "cylinder")
    elif i == 6:  # link 7: wrist housing and flange
        _housing(body, 0.05, 0.055)
        _segment(body, np.array([0.0, 0.0, 0.03]), np.array([0.0, 0.0, 0.1]), 0.045, WHITE, "cylinder")
        _segment(body, np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 0.107]), 0.04, DARK, "cylinder")
        return
    else:
        _housing(body, 0.065 if i < 4 else 0.055)
    p1 = next_origin(i)
    n = np.linalg.norm(p1)
    if n > 1e-6:
        # white link from this joint to the next, stopping short of both housings
        u = p1 / n
        trim = min(0.06, n / 3)
        _segment(body, u * trim, p1 - u * trim, LINK_RADIUS_M * (0.95 if i < 4 else 0.8), WHITE)


def _hand_visuals(hand: Any) -> None:
    """Franka hand: a white box on the flange with two dark fingers (hand frame: z out of the flange)."""
    _visual(hand, "box", WHITE, pos=[0.0, 0.0, 0.032], size=[0.022, 0.1, 0.032])
    _visual(hand, "cylinder", DARK, pos=[0.0, 0.0, 0.004], size=[0.042, 0.004, 0.0])
    for side in (-1.0, 1.0):
        _visual(hand, "box", DARK, pos=[0.0, side * 0.022, 0.087], size=[0.009, 0.01, 0.023])
        _visual(hand, "box", GREY, pos=[0.0, side * 0.035, 0.07], size=[0.012, 0.004, 0.006])
