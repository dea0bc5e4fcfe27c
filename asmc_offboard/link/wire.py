"""MAVLink wire facts shared by both link backends: command ids, type masks, result names."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard import frames

COMMAND_RESEND_S = 1.0
PARAM_RESEND_S = 0.5
ATTITUDE_TYPE_MASK = 7  # ignore body roll/pitch/yaw rates: attitude + thrust
RATES_TYPE_MASK = 128  # ignore attitude: body rates + thrust
# SET_POSITION_TARGET_LOCAL_NED type_mask (1 = ignore): bits 0-2 position, 3-5 velocity, 6-8
# acceleration, 9 force, 10 yaw, 11 yaw rate. Position + velocity + acceleration + yaw, yaw rate
# ignored: PX4 (mavlink_receiver.cpp) takes every field it is not told to ignore; ArduPilot
# (GCS_MAVLink_Copter.cpp) flies pos+vel+acc as set_destination_posvelaccel
POSITION_TARGET_TYPE_MASK = 2048
MAV_FRAME_LOCAL_NED = 1
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_RESULT_ACCEPTED = mavlink2.MAV_RESULT_ACCEPTED
NOT_A_VEHICLE_TYPES = frozenset(
    {
        mavlink2.MAV_TYPE_GCS,
        mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink2.MAV_TYPE_GIMBAL,
        mavlink2.MAV_TYPE_ADSB,
    }
)
RESULT_NAMES = {k: v.name for k, v in mavlink2.enums["MAV_RESULT"].items()}


@dataclass(frozen=True)
class PositionTargetNed:
    """The fields of one SET_POSITION_TARGET_LOCAL_NED as sent: frame, type_mask, NED position
    [m], velocity [m/s], acceleration [m/s²] and yaw [rad, from north clockwise]."""

    coordinate_frame: int
    type_mask: int
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    acc_ned_m_s2: tuple[float, float, float]
    yaw_ned_rad: float


def position_target_ned(pos_enu_m: Sequence[float], vel_enu_m_s: Sequence[float],
                        acc_enu_m_s2: Sequence[float], yaw_rad: float) -> PositionTargetNed:
    """A position target in the package's ENU frame as the wire carries it (both backends);
    ValueError for anything non-finite."""
    vecs = []
    for name, v in (("pos_enu_m", pos_enu_m), ("vel_enu_m_s", vel_enu_m_s),
                    ("acc_enu_m_s2", acc_enu_m_s2)):
        vals = tuple(float(c) for c in v)
        if len(vals) != 3 or not all(math.isfinite(c) for c in vals):
            raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
        vecs.append(tuple(float(c) for c in frames.enu_to_ned(vals)))
    if not math.isfinite(float(yaw_rad)):
        raise ValueError(f"yaw_rad must be finite, got {yaw_rad!r}")
    return PositionTargetNed(MAV_FRAME_LOCAL_NED, POSITION_TARGET_TYPE_MASK, vecs[0], vecs[1],
                             vecs[2], float(frames.yaw_enu_to_ned_rad(float(yaw_rad))))


def result_name(result: int) -> str:
    """MAV_RESULT number -> its name (e.g. 1 -> 'MAV_RESULT_TEMPORARILY_REJECTED')."""
    return RESULT_NAMES.get(int(result), f"MAV_RESULT_{int(result)}")


def message_id(message: str | int) -> int:
    """A MAVLink message name ('LOCAL_POSITION_NED') or id -> id; ValueError if unknown."""
    if isinstance(message, int):
        return message
    name = str(message).upper()
    msg_id = getattr(mavlink2, f"MAVLINK_MSG_ID_{name}", None)
    if msg_id is None:
        raise ValueError(f"unknown MAVLink message {message!r}")
    return int(msg_id)
