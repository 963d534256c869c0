"""tf2_msgs/TFMessage as rosbridge JSON: frames, translation, quaternion xyzw, and no header stamp."""

import numpy as np
from result_samples import T_from_xyz_quat_xyzw

from exocal.geometry import se3
from exocal.robot.tf_publish import StaticTransform, tf_message


def test_tf_message_recomposes_each_transform_and_leaves_the_stamp_out():
    rng = np.random.default_rng(0)
    Ts = [se3.random_pose(rng) for _ in range(3)]
    msg = tf_message([StaticTransform("world", f"cam{i}", T) for i, T in enumerate(Ts)])
    assert [t["child_frame_id"] for t in msg["transforms"]] == ["cam0", "cam1", "cam2"]
    for t, T in zip(msg["transforms"], Ts, strict=True):
        assert t["header"] == {"frame_id": "world"}  # the stamp is rosbridge's to fill
        tr, q = t["transform"]["translation"], t["transform"]["rotation"]
        assert q["w"] >= 0
        got = T_from_xyz_quat_xyzw([tr["x"], tr["y"], tr["z"]], [q["x"], q["y"], q["z"], q["w"]])
        np.testing.assert_allclose(got, T, atol=1e-12)
