"""TfTree: chain composition over seeded random trees (vs the product of edges), stamps, and errors."""

from __future__ import annotations

import numpy as np
import pytest

from exocal.errors import ExocalError
from exocal.geometry import se3
from exocal.geometry.tf_tree import StampedTransform, TfTree, pose_spread, transform_from_xyz_quat_xyzw

SEED = 18
TOL = 1e-12  # float64 products of a few rigid transforms


def _random_tree(rng: np.random.Generator, n: int) -> tuple[TfTree, dict[str, np.ndarray]]:
    """A random tree of frames f1..fn below f0 and every frame's pose in f0 (the truth)."""
    tree = TfTree()
    T_in_root = {"f0": np.eye(4)}
    for i in range(1, n + 1):
        parent = f"f{rng.integers(0, i)}"
        T = se3.random_pose(rng, 1.0)
        stamp = None if rng.random() < 0.3 else float(100 + rng.random())
        tree.set(StampedTransform(parent, f"f{i}", T, stamp))
        T_in_root[f"f{i}"] = T_in_root[parent] @ T
    return tree, T_in_root


def test_lookup_equals_the_product_of_edges():
    rng = np.random.default_rng(SEED)
    for _ in range(10):
        tree, T_in_root = _random_tree(rng, 12)
        for _ in range(20):
            a, b = (f"f{k}" for k in rng.integers(0, 13, 2))
            got = tree.lookup(a, b)
            want = se3.invert(T_in_root[a]) @ T_in_root[b]  # T_b_in_a
            np.testing.assert_allclose(got.T_child_in_parent, want, atol=TOL)
            assert got.chain[0] == a and got.chain[-1] == b
        back = tree.lookup("f5", "f9").T_child_in_parent @ tree.lookup("f9", "f5").T_child_in_parent
        np.testing.assert_allclose(back, np.eye(4), atol=TOL)


def test_chain_and_oldest_stamp():
    tree = TfTree()
    T = se3.make_T(np.eye(3), [0.0, 0.0, 0.1])
    tree.set_all(
        [
            StampedTransform("world", "base", np.eye(4), None),  # static
            StampedTransform("base", "link1", T, 10.5),
            StampedTransform("link1", "hand", T, 10.2),
            StampedTransform("/base", "camera", T, None),  # ROS 1 style id with a leading '/'
        ]
    )
    hand = tree.lookup("world", "hand")
    assert hand.chain == ("world", "base", "link1", "hand")
    assert hand.stamp_s == 10.2
    np.testing.assert_allclose(hand.T_child_in_parent[:3, 3], [0.0, 0.0, 0.2], atol=TOL)
    cam = tree.lookup("camera", "hand")
    assert cam.chain == ("camera", "base", "link1", "hand")
    np.testing.assert_allclose(cam.T_child_in_parent[:3, 3], [0.0, 0.0, 0.1], atol=TOL)
    assert tree.lookup("world", "/camera").stamp_s is None  # all static: never ages
    # a newer edge replaces the old one
    tree.set(StampedTransform("link1", "hand", np.eye(4), 11.0))
    assert tree.lookup("world", "hand").stamp_s == 10.5
    np.testing.assert_allclose(tree.lookup("world", "hand").T_child_in_parent[:3, 3], [0, 0, 0.1], atol=TOL)


def test_errors_name_frames():
    tree = TfTree()
    tree.set(StampedTransform("world", "base", np.eye(4), None))
    tree.set(StampedTransform("odom", "cart", np.eye(4), None))
    with pytest.raises(ExocalError, match=r"child frame 'tool0' is unknown; frames: base, cart, odom, world"):
        tree.lookup("world", "tool0")
    with pytest.raises(ExocalError, match="are not connected"):
        tree.lookup("world", "cart")
    with pytest.raises(ExocalError, match="close a loop"):
        tree.set(StampedTransform("base", "world", np.eye(4), None))
    with pytest.raises(ExocalError, match="two different"):
        tree.set(StampedTransform("a", "a", np.eye(4), None))
    with pytest.raises(ExocalError, match="unit quaternion"):
        transform_from_xyz_quat_xyzw([0, 0, 0], [0, 0, 0, 0])


def test_quaternion_xyzw_and_spread():
    rng = np.random.default_rng(SEED)
    for _ in range(20):
        T = se3.random_pose(rng, 1.0)
        w, x, y, z = se3.R_to_quat_wxyz(T[:3, :3])
        q = np.array([x, y, z, w])  # ROS order
        np.testing.assert_allclose(transform_from_xyz_quat_xyzw(T[:3, 3], 2.0 * q), T, atol=1e-12)
    T0 = se3.random_pose(rng, 1.0)
    T1 = T0 @ se3.make_T(se3.rpy_to_R([0.0, 0.0, 0.01]), [0.001, 0.0, 0.0])
    dt, dr = pose_spread([T0, T1, T0])
    assert dt == pytest.approx(0.001, abs=1e-12) and dr == pytest.approx(0.01, abs=1e-12)
    assert pose_spread([]) == (0.0, 0.0)
