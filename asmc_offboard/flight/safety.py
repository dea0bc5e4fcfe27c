"""In-flight safety checks: geofence, tilt, speed and minimum altitude.

Pure functions of the measured state (no I/O, no clock): the pilot calls ``check_limits`` every
cycle. A breach ends offboard into hold (handback.py); stale telemetry is the session's to judge
(it ends the flight as a link loss).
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
    LIFTOFF = "liftoff"  # a takeoff that never left the ground (flight/pilot.py)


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
