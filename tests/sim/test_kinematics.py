"""FK of the MuJoCo Panda built from the DH table == exocal.kinematics == values derived by hand."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from exocal.geometry import kinematics, se3
from exocal.sim.panda_model import HAND_BODY, build_panda_spec

FK_TOL = 1e-9  # [m] and rotation-matrix entries


def Rx(deg: float) -> np.ndarray:
    return se3.rpy_to_R([np.radians(deg), 0.0, 0.0])


def Rz(deg: float) -> np.ndarray:
    return se3.rpy_to_R([0.0, 0.0, np.radians(deg)])


@pytest.fixture(scope="module")
def mj():
    spec, names = build_panda_spec()
    model = spec.compile()
    return model, mujoco.MjData(model), names


def mj_hand(mj, q) -> np.ndarray:
    model, data, names = mj
    for name, qi in zip(names, q, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = qi
    mujoco.mj_kinematics(model, data)
    b = model.body(HAND_BODY).id
    return se3.make_T(data.xmat[b].reshape(3, 3), data.xpos[b])


def test_joint_names_axes_and_limits(mj):
    model, _, names = mj
    assert names == tuple(f"panda_joint{i}" for i in range(1, 8))
    for name, (lo, hi) in zip(names, kinematics.PANDA_LIMITS_RAD, strict=True):
        j = model.joint(name)
        assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_array_equal(j.axis, [0.0, 0.0, 1.0])  # the DH frame's z axis
        np.testing.assert_allclose(j.range, [lo, hi])
        assert model.jnt_limited[j.id]


def test_fk_matches_kinematics_module(mj):
    arm = kinematics.panda()
    rng = np.random.default_rng(3)
    qs = [np.zeros(7), np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])]
    qs += [rng.uniform(arm.lower_rad, arm.upper_rad) for _ in range(5)]
    for q in qs:
        np.testing.assert_allclose(mj_hand(mj, q), arm.T_hand_in_world(q), atol=FK_TOL)


def test_zero_pose_by_hand(mj):
    # all joints 0: link rotations compose to RotX(0-90+90+90-90+90+90) = RotX(180); link 7 sits at
    # x = a7 = 0.088, z = d1 + d3 + d5 = 0.333 + 0.316 + 0.384, its z points down, the hand 0.107 below.
    expected = se3.make_T(Rx(180) @ Rz(-45), [0.088, 0.0, 0.333 + 0.316 + 0.384 - 0.107])
    np.testing.assert_allclose(expected[:3, 3], [0.088, 0.0, 0.926], atol=1e-12)
    np.testing.assert_allclose(mj_hand(mj, np.zeros(7)), expected, atol=FK_TOL)


def test_base_yaw_by_hand(mj):
    # q1 = +90 deg turns the whole arm about the world z
    q = np.array([np.pi / 2, 0, 0, 0, 0, 0, 0])
    expected = se3.make_T(Rz(90) @ Rx(180) @ Rz(-45), [0.0, 0.088, 0.926])
    np.testing.assert_allclose(mj_hand(mj, q), expected, atol=FK_TOL)


def test_elbow_bent_by_hand(mj):
    # q4 = -90 deg: link 4 at (0.0825, 0, 0.649); link 5 = link 4 + RotX(90) RotZ(-90) RotX(-90) (-0.0825, 0, 0.384)
    # = (0.0825 + 0.384, 0, 0.649 + 0.0825); link 7 another 0.088 below (its x offset points down); link 7's
    # z is -x_world, so the hand is 0.107 back along -x. R_hand = RotX(90) RotZ(-90) RotX(90) RotZ(-45).
    q = np.array([0, 0, 0, -np.pi / 2, 0, 0, 0])
    R = Rx(90) @ Rz(-90) @ Rx(90) @ Rz(-45)
    expected = se3.make_T(R, [0.4665 - 0.107, 0.0, 0.7315 - 0.088])
    np.testing.assert_allclose(expected[:3, 2], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(mj_hand(mj, q), expected, atol=FK_TOL)
