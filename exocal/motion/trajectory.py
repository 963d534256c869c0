"""Velocity-limited smooth joint interpolation (pure core).

A segment from the measured start ``q0`` to the target ``q1`` follows the
minimum-jerk profile ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (tau = t / T), which
has zero velocity and zero acceleration at both ends. Its peak speed is
``PEAK_FACTOR * |dq| / T`` at mid-segment, so choosing
``T >= PEAK_FACTOR * max|dq| / vmax`` keeps every joint at or below ``vmax``.
The duration is rounded up to a whole number of samples, which only lowers the
speed. Because the speed never exceeds ``vmax``, two consecutive samples differ
by at most ``vmax / rate`` (mean-value theorem): the command stream never jumps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from exocal.errors import ExocalError
from exocal.geometry.se3 import Array

#: Peak of ds/dtau for minimum jerk (at tau = 0.5): 30/16.
PEAK_FACTOR = 1.875
#: Conservative default joint speed limit [rad/s].
DEFAULT_MAX_VELOCITY_RAD_S = 0.3
DEFAULT_MIN_DURATION_S = 1.0
DEFAULT_RATE_HZ = 100.0
MIN_RATE_HZ = 50.0
#: The fastest joint speed a calibration move of a real arm may ask for [rad/s] (:func:`check_real_speed`): below the
#: slowest joints' datasheet limits of the arms exocal drives (Panda joints 1-4: 2.175 rad/s; FR3: 2.62);
#: calibration poses need a fraction of it. A simulated arm takes any speed.
MAX_VELOCITY_RAD_S = 2.0
#: The highest command rate [Hz]: JSON over rosbridge keeps pace up to about here (measured on the in-process
#: simulated bridge, 2-core machine: a 2.5 s move took 2.9 s at 100 Hz, 3.1 s at 250 Hz, 3.7 s at 500 Hz; a
#: rate of 10^6 Hz never finished its first move).
MAX_RATE_HZ = 250.0


@dataclass(frozen=True)
class Segment:
    """A sampled segment: ``times_s`` (N,) [s] from 0 and ``positions_rad`` (N, n) [rad], endpoints included."""

    times_s: Array
    positions_rad: Array
    duration_s: float
    rate_hz: float

    @property
    def peak_velocity_rad_s(self) -> float:
        """Largest analytic per-joint speed of the profile [rad/s]."""
        dq = np.abs(self.positions_rad[-1] - self.positions_rad[0])
        return float(PEAK_FACTOR * dq.max() / self.duration_s) if self.duration_s > 0 else 0.0


def min_jerk(tau: ArrayLike) -> Array:
    """Minimum-jerk blend s(tau) in [0, 1] for tau in [0, 1] (clipped)."""
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return t**3 * (10.0 - 15.0 * t + 6.0 * t**2)


def check_settings(max_velocity_rad_s: float, min_duration_s: float, rate_hz: float) -> None:
    """Refuse unsafe or meaningless settings (raises ExocalError naming the option)."""
    if not (math.isfinite(max_velocity_rad_s) and max_velocity_rad_s > 0):
        raise ExocalError(f"`max_velocity_rad_s`: expected a positive speed in rad/s, got {max_velocity_rad_s}")
    if not (math.isfinite(min_duration_s) and min_duration_s >= 0):
        raise ExocalError(f"`min_duration_s`: expected a duration >= 0 s, got {min_duration_s}")
    if not (math.isfinite(rate_hz) and MIN_RATE_HZ <= rate_hz <= MAX_RATE_HZ):
        raise ExocalError(
            f"`rate_hz`: expected a command rate of {MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} Hz (rosbridge carries no more), "
            f"got {rate_hz}"
        )


def check_real_speed(max_velocity_rad_s: float) -> None:
    """Refuse a speed limit above :data:`MAX_VELOCITY_RAD_S` for a real arm."""
    if max_velocity_rad_s > MAX_VELOCITY_RAD_S:
        raise ExocalError(
            f"`max_velocity_rad_s`: expected at most {MAX_VELOCITY_RAD_S:g} rad/s for a real arm (its joints' limits "
            f"are 2.2-2.6 rad/s), got {max_velocity_rad_s}"
        )


def segment_duration_s(q0_rad: ArrayLike, q1_rad: ArrayLike, max_velocity_rad_s: float, min_duration_s: float) -> float:
    """max(min_duration, PEAK_FACTOR * max|q1 - q0| / vmax) [s]."""
    dq = np.abs(np.asarray(q1_rad, dtype=np.float64) - np.asarray(q0_rad, dtype=np.float64))
    peak = float(dq.max()) if dq.size else 0.0
    return max(float(min_duration_s), PEAK_FACTOR * peak / float(max_velocity_rad_s))


def plan_segment(
    q0_rad: ArrayLike,
    q1_rad: ArrayLike,
    max_velocity_rad_s: float = DEFAULT_MAX_VELOCITY_RAD_S,
    min_duration_s: float = DEFAULT_MIN_DURATION_S,
    rate_hz: float = DEFAULT_RATE_HZ,
) -> Segment:
    """Sample a minimum-jerk segment from ``q0`` (n,) [rad] to ``q1`` (n,) [rad] at ``rate_hz``.

    The first sample is exactly ``q0`` and the last exactly ``q1``; no joint moves faster
    than ``max_velocity_rad_s`` anywhere on the continuous profile.
    """
    check_settings(max_velocity_rad_s, min_duration_s, rate_hz)
    q0 = np.asarray(q0_rad, dtype=np.float64).reshape(-1)
    q1 = np.asarray(q1_rad, dtype=np.float64).reshape(-1)
    if q0.shape != q1.shape:
        raise ExocalError(f"trajectory: start has {q0.size} joints but target has {q1.size}")
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(q1))):
        raise ExocalError("trajectory: start and target joints must be finite numbers")
    t_min = segment_duration_s(q0, q1, max_velocity_rad_s, min_duration_s)
    n_steps = max(1, math.ceil(t_min * rate_hz - 1e-9))
    duration = n_steps / rate_hz
    times = np.arange(n_steps + 1, dtype=np.float64) / rate_hz
    s = min_jerk(times / duration)
    positions = q0[None, :] + s[:, None] * (q1 - q0)[None, :]
    positions[0], positions[-1] = q0, q1
    return Segment(times_s=times, positions_rad=positions, duration_s=duration, rate_hz=float(rate_hz))
