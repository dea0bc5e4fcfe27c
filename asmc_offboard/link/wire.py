"""MAVLink wire facts shared by both link backends: command ids, type masks, result names."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

COMMAND_RESEND_S = 1.0
PARAM_RESEND_S = 0.5
ATTITUDE_TYPE_MASK = 7  # ignore body roll/pitch/yaw rates: attitude + thrust
RATES_TYPE_MASK = 128  # ignore attitude: body rates + thrust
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
