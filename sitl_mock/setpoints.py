"""Decoding of the companion's setpoint messages into `Setpoint`s (wire NED/FRD -> ENU/FLU).

SET_ATTITUDE_TARGET (82) ``type_mask`` bits (1 = ignore): 1 roll rate, 2 pitch rate, 4 yaw rate,
32 thrust_body is set (use ``thrust_body`` instead of ``thrust``), 64 throttle, 128 attitude.
``q`` is (w, x, y, z) rotating NED to FRD; body rates are FRD rad/s.

SET_POSITION_TARGET_LOCAL_NED (84) ``type_mask`` bits (1 = ignore): 1|2|4 position, 8|16|32
velocity, 64|128|256 acceleration, 512 force, 1024 yaw, 2048 yaw rate; only
``MAV_FRAME_LOCAL_NED`` (1) is accepted.

The personality rules (what is accepted when) live in px4.py / ardupilot.py; this module only
reads the fields and converts frames with `asmc_offboard.frames`.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from asmc_offboard import frames
from sitl_mock.autopilot import Setpoint, SetpointKind

ATT_IGNORE_ROLL_RATE = 1
ATT_IGNORE_PITCH_RATE = 2
ATT_IGNORE_YAW_RATE = 4
ATT_RATES_IGNORE = 7
ATT_THRUST_BODY_SET = 32
ATT_IGNORE_THROTTLE = 64
ATT_IGNORE_ATTITUDE = 128

POS_IGNORE_POSITION = 7
POS_IGNORE_VELOCITY = 56
POS_IGNORE_YAW = 1024
MAV_FRAME_LOCAL_NED = 1
MAX_BODY_RATE_RAD_S = 2.0 * math.pi  # commanded body rates are clipped to this (both autopilots
# limit rates; PX4's MC_*RATE_MAX defaults are 200-220 deg/s)
MAX_TARGET_POS_M = 1e5  # position targets farther than this from home are refused
MAX_TARGET_VEL_M_S = 100.0


@dataclass(frozen=True)
class AttitudeTargetFields:
    """The raw fields of a SET_ATTITUDE_TARGET, checked for finiteness."""

    type_mask: int
    q_ned_frd: tuple[float, float, float, float]
    rates_frd_rad_s: tuple[float, float, float]
    thrust: float
    thrust_body: tuple[float, float, float]

    @property
    def attitude_ignored(self) -> bool:
        return bool(self.type_mask & ATT_IGNORE_ATTITUDE)

    @property
    def throttle_ignored(self) -> bool:
        return bool(self.type_mask & ATT_IGNORE_THROTTLE)

    @property
    def rate_bits(self) -> int:
        return self.type_mask & ATT_RATES_IGNORE

    def q_norm(self) -> float:
        return math.sqrt(sum(c * c for c in self.q_ned_frd))


def thrust_body_of(msg: object) -> tuple[float, float, float]:
    """SET_ATTITUDE_TARGET.thrust_body (a MAVLink 2 extension).

    pymavlink 2.4.50's dialects predate the field, so it is read from the frame: payload bytes
    39..50 (three float32; MAVLink 2 drops trailing zero bytes, so missing bytes are zeros).
    """
    tb = getattr(msg, "thrust_body", None)
    if tb is not None:
        return tuple(float(c) for c in tb)
    buf = bytes(msg.get_msgbuf())
    if not buf or buf[0] != 0xFD:
        return (0.0, 0.0, 0.0)
    payload = buf[10:10 + buf[1]]
    ext = payload[39:51].ljust(12, b"\x00")
    return struct.unpack("<3f", ext)


def read_attitude_target(msg: object) -> AttitudeTargetFields | None:
    """The fields of a SET_ATTITUDE_TARGET message; None if any used number is not finite."""
    q = tuple(float(c) for c in msg.q)
    rates = (float(msg.body_roll_rate), float(msg.body_pitch_rate), float(msg.body_yaw_rate))
    tb = thrust_body_of(msg) if int(msg.type_mask) & ATT_THRUST_BODY_SET else (0.0, 0.0, 0.0)
    f = AttitudeTargetFields(int(msg.type_mask), q, rates, float(msg.thrust), tb)
    used = list(rates) if f.rate_bits != ATT_RATES_IGNORE else []
    if not f.attitude_ignored:
        used += list(q)
    if not f.throttle_ignored:
        used += list(tb) if f.type_mask & ATT_THRUST_BODY_SET else [f.thrust]
    if not all(math.isfinite(v) for v in used):
        return None
    return f


def attitude_setpoint(f: AttitudeTargetFields, t_s: float, thrust_norm: float,
                      use_rates: bool) -> Setpoint:
    """An attitude (+ thrust) or body-rate (+ thrust) setpoint in ENU/FLU from checked fields."""
    if use_rates:
        rates_flu = np.clip(frames.rates_frd_to_flu_rad_s(f.rates_frd_rad_s),
                            -MAX_BODY_RATE_RAD_S, MAX_BODY_RATE_RAD_S)
        return Setpoint(t_s=t_s, kind=SetpointKind.RATES,
                        rates_flu_rad_s=tuple(float(v) for v in rates_flu),
                        thrust_norm=thrust_norm, q_ned_frd=f.q_ned_frd)
    q_unit = frames.quat_normalize(f.q_ned_frd)
    euler_ned = frames.quat_to_euler(q_unit)
    euler_enu = frames.euler_ned_frd_to_enu_flu_rad(euler_ned)
    return Setpoint(t_s=t_s, kind=SetpointKind.ATTITUDE,
                    euler_enu_rad=tuple(float(v) for v in euler_enu), thrust_norm=thrust_norm,
                    q_ned_frd=tuple(float(v) for v in q_unit))


def position_setpoint(msg: object, t_s: float, current_yaw_enu_rad: float) -> Setpoint | None:
    """A SET_POSITION_TARGET_LOCAL_NED as a position/velocity Setpoint; None if unusable."""
    if int(msg.coordinate_frame) != MAV_FRAME_LOCAL_NED:
        return None
    mask = int(msg.type_mask)
    pos = vel = None
    if not mask & POS_IGNORE_POSITION:
        p = (float(msg.x), float(msg.y), float(msg.z))
        if not all(math.isfinite(v) and abs(v) <= MAX_TARGET_POS_M for v in p):
            return None
        pos = tuple(float(v) for v in frames.pos_ned_to_enu_m(p))
    if not mask & POS_IGNORE_VELOCITY:
        v = (float(msg.vx), float(msg.vy), float(msg.vz))
        if not all(math.isfinite(c) and abs(c) <= MAX_TARGET_VEL_M_S for c in v):
            return None
        vel = tuple(float(c) for c in frames.vel_ned_to_enu_m_s(v))
    if pos is None and vel is None:
        return None
    yaw = current_yaw_enu_rad
    if not mask & POS_IGNORE_YAW and math.isfinite(float(msg.yaw)):
        yaw = float(frames.yaw_ned_to_enu_rad(float(msg.yaw)))
    return Setpoint(t_s=t_s, kind=SetpointKind.POSITION, pos_enu_m=pos, vel_enu_m_s=vel,
                    yaw_rad=yaw)


def command_position_setpoint(sim: object, sp: Setpoint, st: object) -> None:
    """Feed a POSITION setpoint to the sim's cascade (velocity-only: track from where it is)."""
    vel = sp.vel_enu_m_s or (0.0, 0.0, 0.0)
    pos = sp.pos_enu_m if sp.pos_enu_m is not None else tuple(np.asarray(st.pos_enu_m, float))
    sim.command_position(pos, vel, yaw_rad=sp.yaw_rad if sp.yaw_rad is not None else 0.0)
