"""The commanded speed a follower sees: the largest joint change over any time window of a command stream."""

from __future__ import annotations

import numpy as np


def max_window_speed(times_s, q_rad, window_s: float) -> float:
    """Largest max-joint |dq| / window_s [rad/s] over any window, the receiver holding the last command.

    ``times_s`` (N,) [s] ascending, ``q_rad`` (N, n) [rad]. A window opening just before command i
    sees the command held before it (i - 1) change to the last one that arrived less than
    ``window_s`` after command i.
    """
    t = np.asarray(times_s, dtype=np.float64)
    q = np.asarray(q_rad, dtype=np.float64)
    worst = 0.0
    for i in range(1, len(t)):
        j = int(np.searchsorted(t, t[i] + window_s - 1e-9, side="left")) - 1
        worst = max(worst, float(np.abs(q[j] - q[i - 1]).max()) / window_s)
    return worst
