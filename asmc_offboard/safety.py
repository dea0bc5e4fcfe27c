"""In-flight safety checks: geofence, tilt, speed and minimum altitude, plus link health.

Pure functions of the measured state (no I/O, no clock): the control loop calls ``check_limits``
every cycle and ``LinkHealth.update`` with wall-clock ``time.monotonic()`` samples it took itself.
A breach ends offboard into hold (session.py); stale telemetry ends it as a link loss.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from asmc_offboard.mission import SafetyLimits


class BreachKind(enum.Enum):
    GEOFENCE = "geofence"
    TILT = "tilt"
    SPEED = "speed"
    MIN_ALTITUDE = "min_altitude"


@dataclass(frozen=True)
class Breach:
    """A violated limit: what, the measured value and the limit (SI units)."""

    kind: BreachKind
    value: float
    limit: float
    message: str


def tilt_rad(roll_rad: float, pitch_rad: float) -> float:
    """Angle between body z and world z for Z-Y-X Euler angles."""
    return math.acos(max(-1.0, min(1.0, math.cos(roll_rad) * math.cos(pitch_rad))))


def check_limits(limits: SafetyLimits, pos_rel_enu_m: np.ndarray, vel_enu_m_s: np.ndarray,
                 roll_rad: float, pitch_rad: float, airborne: bool) -> Breach | None:
    """First violated limit, or None.

    pos_rel_enu_m: position relative to the mission origin (ENU, m). airborne: True between the end
    of the takeoff and the start of the land segment (the minimum altitude applies only then).
    """
    fence = ((limits.geofence_x_m, "x"), (limits.geofence_y_m, "y"), (limits.geofence_z_m, "z"))
    for i, ((lo, hi), axis) in enumerate(fence):
        p = float(pos_rel_enu_m[i])
        if p < lo or p > hi:
            limit = lo if p < lo else hi
            return Breach(BreachKind.GEOFENCE, p, limit,
                          f"geofence: {axis} = {p:.2f} m outside [{lo:g}, {hi:g}] m")
    tilt = tilt_rad(roll_rad, pitch_rad)
    if tilt > limits.max_tilt_rad:
        return Breach(BreachKind.TILT, tilt, limits.max_tilt_rad,
                      f"tilt {math.degrees(tilt):.1f} deg above "
                      f"{math.degrees(limits.max_tilt_rad):.1f} deg")
    speed = float(np.linalg.norm(vel_enu_m_s))
    if speed > limits.max_speed_m_s:
        return Breach(BreachKind.SPEED, speed, limits.max_speed_m_s,
                      f"speed {speed:.2f} m/s above {limits.max_speed_m_s:g} m/s")
    z = float(pos_rel_enu_m[2])
    if airborne and z < limits.min_altitude_m:
        return Breach(BreachKind.MIN_ALTITUDE, z, limits.min_altitude_m,
                      f"altitude {z:.2f} m below {limits.min_altitude_m:g} m")
    return None


class LinkHealth:
    """Telemetry freshness on the wall clock: stale after stale_after_s without a new sample.

    ``update(now_s, fresh)`` is called every loop turn with time.monotonic(); ``age_s`` is the wall
    time since the last fresh sample; ``rate_hz`` an exponentially smoothed sample rate.
    """

    def __init__(self, stale_after_s: float) -> None:
        if stale_after_s <= 0.0:
            raise ValueError(f"stale_after_s = {stale_after_s!r}; allowed > 0")
        self.stale_after_s = float(stale_after_s)
        self._last_fresh_s: float | None = None
        self._now_s = 0.0
        self.rate_hz = 0.0

    def start(self, now_s: float) -> None:
        self._last_fresh_s = now_s
        self._now_s = now_s

    def update(self, now_s: float, fresh: bool) -> None:
        self._now_s = now_s
        if self._last_fresh_s is None:
            self._last_fresh_s = now_s
        if fresh:
            gap = now_s - self._last_fresh_s
            if gap > 0.0:
                self.rate_hz = 0.9 * self.rate_hz + 0.1 / gap
            self._last_fresh_s = now_s

    @property
    def age_s(self) -> float:
        return 0.0 if self._last_fresh_s is None else self._now_s - self._last_fresh_s

    @property
    def stale(self) -> bool:
        return self.age_s > self.stale_after_s
