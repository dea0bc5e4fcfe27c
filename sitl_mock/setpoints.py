"""Decoding of the companion's setpoint messages into `Setpoint`s (wire NED/FRD -> ENU/FLU).

SET_ATTITUDE_TARGET (82) ``type_mask`` bits (1 = ignore): 1 roll rate, 2 pitch rate, 4 yaw rate,
32 thrust_body is set (use ``thrust_body`` instead of ``thrust``), 64 throttle, 128 attitude.
``q`` is (w, x, y, z) rotating NED to FRD; body rates are FRD rad/s.

SET_POSITION_TARGET_LOCAL_NED (84) ``type_mask`` bits (1 = ignore): 1|2|4 position, 8|16|32
velocity, 64|128|256 acceleration, 512 force, 1024 yaw, 2048 yaw rate. PX4 ignores axis by
axis, ArduPilot a whole group when any of its bits is set (``per_axis``); which frames and
combinations each accepts is the personality's (docs/mock.md).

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
POS_IGNORE_ACCELERATION = 448
POS_FORCE_SET = 512
POS_IGNORE_YAW = 1024
POS_IGNORE_YAW_RATE = 2048
MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_LOCAL_OFFSET_NED = 7
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9
MAX_BODY_RATE_RAD_S = 2.0 * math.pi  # commanded body rates are clipped to this (both autopilots
# limit rates; PX4's MC_*RATE_MAX defaults are 200-220 deg/s)
MAX_TARGET_POS_M = 1e5  # position targets farther than this from home are refused
MAX_TARGET_VEL_M_S = 100.0
MAX_TARGET_ACC_M_S2 = 100.0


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


@dataclass(frozen=True)
class PositionTargetFields:
    """The raw fields of a SET_POSITION_TARGET_LOCAL_NED (wire frame, NED, rad)."""

    frame: int
    type_mask: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    acc_ned_m_s2: tuple[float, float, float]
    yaw_ned_rad: float

    def ignores(self, bits: int) -> bool:
        """Any of ``bits`` set (ArduPilot reads each group this way)."""
        return bool(self.type_mask & bits)

    @property
    def force(self) -> bool:
        return bool(self.type_mask & POS_FORCE_SET)


def read_position_target(msg: object) -> PositionTargetFields:
    return PositionTargetFields(
        int(msg.coordinate_frame), int(msg.type_mask),
        (float(msg.x), float(msg.y), float(msg.z)),
        (float(msg.vx), float(msg.vy), float(msg.vz)),
        (float(msg.afx), float(msg.afy), float(msg.afz)), float(msg.yaw))


def _group(values: tuple[float, float, float], mask: int, first_bit: int, per_axis: bool,
           limit: float) -> tuple[float, float, float] | None | bool:
    """One NED group of a position target: its values with ignored axes NaN (``per_axis``,
    PX4) or None when any of its bits is set (ArduPilot) / all are (PX4); False if a used value
    is not finite or beyond ``limit``."""
    ignored = [bool(mask & (first_bit << i)) for i in range(3)]
    if all(ignored) or (not per_axis and any(ignored)):
        return None
    out = tuple(math.nan if ig else float(v) for v, ig in zip(values, ignored, strict=True))
    used = [v for v, ig in zip(out, ignored, strict=True) if not ig]
    if not all(math.isfinite(v) and abs(v) <= limit for v in used):
        return False
    return out


def position_setpoint(f: PositionTargetFields, t_s: float, current_yaw_enu_rad: float,
                      per_axis: bool) -> Setpoint | None:
    """A LOCAL_NED position target as a POSITION Setpoint in ENU (groups or axes the type_mask
    ignores: None / NaN, see `Setpoint`); None if nothing usable is left or a used value is
    not finite. The frame and the allowed combinations are the personality's to check."""
    mask = f.type_mask
    groups = []
    for values, bit, limit in ((f.pos_ned_m, 1, MAX_TARGET_POS_M),
                               (f.vel_ned_m_s, 8, MAX_TARGET_VEL_M_S),
                               (f.acc_ned_m_s2, 64, MAX_TARGET_ACC_M_S2)):
        g = _group(values, mask, bit, per_axis, limit)
        if g is False:
            return None
        groups.append(None if g is None else tuple(float(v) for v in frames.ned_to_enu(g)))
    pos, vel, acc = groups
    if pos is None and vel is None and acc is None:
        return None
    yaw = current_yaw_enu_rad
    if not mask & POS_IGNORE_YAW and math.isfinite(f.yaw_ned_rad):
        yaw = float(frames.yaw_ned_to_enu_rad(f.yaw_ned_rad))
    return Setpoint(t_s=t_s, kind=SetpointKind.POSITION, pos_enu_m=pos, vel_enu_m_s=vel,
                    yaw_rad=yaw, acc_enu_m_s2=acc)


def command_position_setpoint(sim: object, sp: Setpoint, st: object,
                              hold_only: bool = False) -> None:
    """Feed a POSITION setpoint to the sim's cascade: an ignored position (group or axis) is
    tracked from where the vehicle is, an ignored velocity or acceleration is zero (no
    feed-forward). ``hold_only``: the position alone (ArduPilot after GUID_TIMEOUT).

    ``st`` is what the autopilot's estimator reports (`AutopilotCore.st`); the sim's cascade
    runs on the true state, so the target is moved by the estimate's error (estimate - truth):
    the autopilot flies its estimate onto the target, as the real ones do, and the error the
    companion sees against its reference is the tracking error, not the estimate's."""
    truth = sim.state(noisy=False)
    d_pos = np.asarray(st.pos_enu_m, float) - np.asarray(truth.pos_enu_m, float)
    d_vel = np.asarray(st.vel_enu_m_s, float) - np.asarray(truth.vel_enu_m_s, float)
    here = np.asarray(st.pos_enu_m, float)
    pos = here.copy() if sp.pos_enu_m is None else np.where(np.isnan(sp.pos_enu_m), here,
                                                            sp.pos_enu_m)
    vel = np.zeros(3) if sp.vel_enu_m_s is None or hold_only else np.nan_to_num(sp.vel_enu_m_s)
    acc = np.zeros(3) if sp.acc_enu_m_s2 is None or hold_only else np.nan_to_num(sp.acc_enu_m_s2)
    sim.command_position(tuple(pos - d_pos), tuple(vel - d_vel), tuple(acc),
                         yaw_rad=sp.yaw_rad if sp.yaw_rad is not None else 0.0)
