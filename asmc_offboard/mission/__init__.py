"""Mission scripts: YAML files of segments compiled into one smooth reference r(t).

A mission file (``configs/missions/*.yaml``) holds a name, safety limits and a list of segments:

    name: rising-circle
    safety: {geofence_enu_m: {x: [-5, 5], y: [-5, 5], z: [-0.5, 6]},
             max_tilt_deg: 35, max_speed_m_s: 3, min_altitude_m: 0.3}
    segments:
      - {kind: takeoff, altitude_m: 1.0, speed_m_s: 0.5}
      - {kind: hold, duration_s: 2}
      - {kind: trajectory, shape: rising_circle, radius_m: 1, omega_rad_s: 0.5,
         climb_m_s: 0.1, duration_s: 30}
      - {kind: land, speed_m_s: 0.4}

Segment kinds and their keys are in ``SEGMENT_KEYS``; trajectory shapes and theirs in ``SHAPE_KEYS``.
Every position is ENU metres relative to the point where the vehicle armed (the mission's origin);
trajectory shapes are placed so that they start where the previous segment ended.

Smoothness: goto, takeoff and land legs are minimum-jerk (position, velocity and acceleration
continuous, zero velocity and acceleration at both ends); trajectory segments are entered and left
through a time warp whose speed ramps 0 -> 1 -> 0 with zero slope at the ends over ``ramp_s``, so the
sliding surface never sees a step in the reference position, velocity or acceleration.

Timed actions (``actions``: set a parameter, a gripper or a servo at a mission time or a segment's
start; ``on_refused``; ``restore_params``) are ``actions.py``'s.

Errors raise ``MissionError`` naming the file, the segment (index and kind) and the key, with the
allowed values. This module does no I/O besides reading the mission file in ``load_mission``.
"""

from asmc_offboard.mission.actions import (
    ActionKind,
    MissionAction,
    MissionActions,
    OnRefused,
)
from asmc_offboard.mission.loader import SEGMENT_KEYS, SHAPE_KEYS, compile_mission, load_mission
from asmc_offboard.mission.model import (
    MIN_JERK_PEAK_SPEED,
    Mission,
    Reference,
    SafetyLimits,
    Segment,
    SegmentKind,
    Shape,
    _warp,
    min_jerk,
    shape_function,
)

__all__ = [
    "ActionKind", "MissionAction", "MissionActions", "OnRefused",
    "MIN_JERK_PEAK_SPEED", "SEGMENT_KEYS", "SHAPE_KEYS", "Mission", "Reference", "SafetyLimits",
    "Segment", "SegmentKind", "Shape", "_warp", "compile_mission", "load_mission", "min_jerk",
    "shape_function",
]
