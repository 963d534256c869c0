"""The loopback rosbridge peer (SimBridge) the robot tests talk to over real roslibpy."""

from collections.abc import Iterator

import pytest
from sim_arm import MODEL, Q_START

from exocal.robot.sim_bridge import SimBridge


@pytest.fixture
def sim() -> Iterator[SimBridge]:
    bridge = SimBridge(model=MODEL, q0_rad=Q_START, tau_s=0.01)
    bridge.start()
    yield bridge
    bridge.stop()
