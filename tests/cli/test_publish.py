"""`exocal publish` over the REAL roslibpy client against the loopback bridge: latched /tf_static, refused port."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
import result_samples
import roslibpy
from result_samples import T_from_xyz_quat_xyzw
from typer.testing import CliRunner

from exocal.cli.app import app
from exocal.files import result_frames
from exocal.robot.sim_bridge import SimBridge

runner = CliRunner()
TOL = 1e-12  # JSON floats round-trip exactly
#: how long `exocal publish` holds the latched topic [s]: the late subscriber below got the message 0.05-0.28 s
#: after the CLI started (4 runs at load average 5 on 2 cores), so 1.5 s leaves a 5x margin
HOLD_S = "1.5"


def _wait(pred, timeout_s: float = 5.0) -> bool:
    t0 = time.monotonic()
    while not pred() and time.monotonic() - t0 < timeout_s:
        time.sleep(0.02)
    return bool(pred())


@pytest.mark.slow
def test_publish_latches_tf_static_for_a_late_subscriber(tmp_path: Path) -> None:
    res = result_samples.bimanual(np.random.default_rng(0))
    src = tmp_path / "bimanual.json"
    src.write_text(res.model_dump_json())
    bridge = SimBridge()
    bridge.publish_tf = False  # only what `exocal publish` sends, not the simulated arm's own tree
    port = bridge.start()
    out: dict[str, object] = {}
    try:
        cli = threading.Thread(
            target=lambda: out.update(
                r=runner.invoke(
                    app, ["publish", str(src), "--host", "127.0.0.1", "--port", str(port), "--hold", HOLD_S]
                )
            )
        )
        cli.start()
        assert _wait(lambda: any(t == "/tf_static" for t, _ in bridge.published))
        # a subscriber that connects AFTER the publish still gets it: the topic is latched
        ros = roslibpy.Ros(host="127.0.0.1", port=port, transport="asyncio")
        ros.run(timeout=5.0)
        got: list[dict] = []
        try:
            topic = roslibpy.Topic(ros, "/tf_static", "tf2_msgs/TFMessage")
            topic.subscribe(got.append)
            assert _wait(lambda: len(got) > 0)
            topic.unsubscribe()
        finally:
            ros.close()
        cli.join(10.0)
    finally:
        bridge.stop()
    r = out["r"]
    assert r.exit_code == 0, r.output  # type: ignore[attr-defined]
    assert "published 2 transform(s) on /tf_static (latched)" in r.output  # type: ignore[attr-defined]
    msg = got[0]
    want = result_frames.result_transforms(res)
    assert len(msg["transforms"]) == len(want) == 2
    for tf, w in zip(msg["transforms"], want, strict=True):
        assert tf["header"]["frame_id"] == w.parent and tf["child_frame_id"] == w.child
        assert "stamp" not in tf["header"]  # left to rosbridge
        t, q = tf["transform"]["translation"], tf["transform"]["rotation"]
        T = T_from_xyz_quat_xyzw([t["x"], t["y"], t["z"]], [q["x"], q["y"], q["z"], q["w"]])
        np.testing.assert_allclose(T, w.T_child_in_parent, atol=1e-9, rtol=0)


def test_publish_to_a_closed_port_is_a_one_line_error(tmp_path: Path) -> None:
    src = tmp_path / "calibration.json"
    src.write_text(result_samples.calibration(np.random.default_rng(1)).model_dump_json())
    probe = SimBridge()
    port = probe.start()
    probe.stop()
    r = runner.invoke(app, ["publish", str(src), "--host", "127.0.0.1", "--port", str(port), "--timeout", "30"])
    assert r.exit_code == 1
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: could not connect to rosbridge at ws://127.0.0.1:{port}")
    assert f"connection refused by 127.0.0.1:{port}" in lines[0]
