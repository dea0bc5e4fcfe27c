"""Autopilot kinds, generic flight modes and their per-autopilot wire encodings (docs/mavlink.md).

PX4 encodes a mode as (main, sub): ``MAV_CMD_DO_SET_MODE`` takes param1 =
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 = main, param3 = sub, and HEARTBEAT reports
``custom_mode = main << 16 | sub << 24``. ArduPilot Copter uses one number in both places
(param2 of DO_SET_MODE, HEARTBEAT.custom_mode).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12


class AutopilotKind(enum.Enum):
    """Which autopilot firmware is on the other end of the link."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"

    @classmethod
    def from_heartbeat_autopilot(cls, mav_autopilot: int) -> AutopilotKind | None:
        """HEARTBEAT.autopilot (MAV_AUTOPILOT) -> kind, or None when it is neither."""
        return {MAV_AUTOPILOT_PX4: cls.PX4, MAV_AUTOPILOT_ARDUPILOTMEGA: cls.ARDUPILOT}.get(
            mav_autopilot
        )

    @classmethod
    def parse(cls, text: str | AutopilotKind) -> AutopilotKind:
        """'px4' / 'ardupilot' (case-insensitive) -> kind; ValueError naming the choices."""
        if isinstance(text, AutopilotKind):
            return text
        try:
            return cls(str(text).strip().lower())
        except ValueError:
            choices = ", ".join(k.value for k in cls)
            raise ValueError(f"unknown autopilot {text!r}; expected one of: {choices}") from None


class FlightMode(enum.Enum):
    """Autopilot-independent flight modes; not every mode exists on every autopilot."""

    OFFBOARD = "offboard"  # PX4 OFFBOARD
    GUIDED = "guided"  # ArduPilot GUIDED (accepts SET_ATTITUDE_TARGET, has local position)
    GUIDED_NOGPS = "guided_nogps"  # ArduPilot GUIDED_NOGPS
    HOLD = "hold"  # PX4 AUTO.LOITER, ArduPilot LOITER
    BRAKE = "brake"  # ArduPilot BRAKE
    LAND = "land"  # PX4 AUTO.LAND, ArduPilot LAND
    RETURN = "return"  # PX4 AUTO.RTL, ArduPilot RTL
    TAKEOFF = "takeoff"  # PX4 AUTO.TAKEOFF
    MISSION = "mission"  # PX4 AUTO.MISSION, ArduPilot AUTO
    POSITION = "position"  # PX4 POSCTL, ArduPilot POSHOLD
    ALTITUDE = "altitude"  # PX4 ALTCTL, ArduPilot ALT_HOLD
    STABILIZE = "stabilize"  # PX4 STABILIZED, ArduPilot STABILIZE
    ACRO = "acro"
    MANUAL = "manual"  # PX4 MANUAL
    UNKNOWN = "unknown"  # a custom_mode this table does not know


class LandedState(enum.IntEnum):
    """EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4

    @classmethod
    def from_wire(cls, value: int) -> LandedState:
        try:
            return cls(int(value))
        except ValueError:
            return cls.UNDEFINED


# PX4 main modes and AUTO sub modes (px4_custom_mode.h)
PX4_MAIN_MANUAL, PX4_MAIN_ALTCTL, PX4_MAIN_POSCTL, PX4_MAIN_AUTO = 1, 2, 3, 4
PX4_MAIN_ACRO, PX4_MAIN_OFFBOARD, PX4_MAIN_STABILIZED = 5, 6, 7
PX4_SUB_AUTO_TAKEOFF, PX4_SUB_AUTO_LOITER, PX4_SUB_AUTO_MISSION = 2, 3, 4
PX4_SUB_AUTO_RTL, PX4_SUB_AUTO_LAND = 5, 6

PX4_MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (PX4_MAIN_MANUAL, 0),
    FlightMode.ALTITUDE: (PX4_MAIN_ALTCTL, 0),
    FlightMode.POSITION: (PX4_MAIN_POSCTL, 0),
    FlightMode.TAKEOFF: (PX4_MAIN_AUTO, PX4_SUB_AUTO_TAKEOFF),
    FlightMode.HOLD: (PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER),
    FlightMode.MISSION: (PX4_MAIN_AUTO, PX4_SUB_AUTO_MISSION),
    FlightMode.RETURN: (PX4_MAIN_AUTO, PX4_SUB_AUTO_RTL),
    FlightMode.LAND: (PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND),
    FlightMode.ACRO: (PX4_MAIN_ACRO, 0),
    FlightMode.OFFBOARD: (PX4_MAIN_OFFBOARD, 0),
    FlightMode.STABILIZE: (PX4_MAIN_STABILIZED, 0),
}
_PX4_DECODE = {v: k for k, v in PX4_MODES.items()}

ARDUPILOT_COPTER_MODES: dict[FlightMode, int] = {
    FlightMode.STABILIZE: 0,
    FlightMode.ACRO: 1,
    FlightMode.ALTITUDE: 2,  # ALT_HOLD
    FlightMode.MISSION: 3,  # AUTO
    FlightMode.GUIDED: 4,
    FlightMode.HOLD: 5,  # LOITER
    FlightMode.RETURN: 6,  # RTL
    FlightMode.LAND: 9,
    FlightMode.POSITION: 16,  # POSHOLD
    FlightMode.BRAKE: 17,
    FlightMode.GUIDED_NOGPS: 20,
}
_ARDUPILOT_DECODE = {v: k for k, v in ARDUPILOT_COPTER_MODES.items()}


@dataclass(frozen=True)
class ModeCommand:
    """The three leading params of MAV_CMD_DO_SET_MODE (176) and the HEARTBEAT custom_mode."""

    param1_base_mode: float
    param2_custom_mode: float
    param3_custom_sub_mode: float
    heartbeat_custom_mode: int


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4 HEARTBEAT.custom_mode for (main, sub): main << 16 | sub << 24."""
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


def encode_mode(autopilot: AutopilotKind, mode: FlightMode) -> ModeCommand:
    """FlightMode -> DO_SET_MODE params for this autopilot; ValueError if it has no such mode."""
    if autopilot is AutopilotKind.PX4:
        if mode not in PX4_MODES:
            raise ValueError(
                f"PX4 has no flight mode {mode.name}; known: "
                + ", ".join(m.name for m in PX4_MODES)
            )
        main, sub = PX4_MODES[mode]
        return ModeCommand(
            float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
            float(main),
            float(sub),
            px4_custom_mode(main, sub),
        )
    if autopilot is AutopilotKind.ARDUPILOT:
        if mode not in ARDUPILOT_COPTER_MODES:
            raise ValueError(
                f"ArduPilot Copter has no flight mode {mode.name}; known: "
                + ", ".join(m.name for m in ARDUPILOT_COPTER_MODES)
            )
        number = ARDUPILOT_COPTER_MODES[mode]
        return ModeCommand(float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(number), 0.0, number)
    raise ValueError(f"unknown autopilot {autopilot!r}")


def decode_mode(autopilot: AutopilotKind | None, custom_mode: int) -> FlightMode:
    """HEARTBEAT.custom_mode -> FlightMode (UNKNOWN for modes outside the table)."""
    custom_mode = int(custom_mode)
    if autopilot is AutopilotKind.PX4:
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        if main != PX4_MAIN_AUTO:
            sub = 0
        return _PX4_DECODE.get((main, sub), FlightMode.UNKNOWN)
    if autopilot is AutopilotKind.ARDUPILOT:
        return _ARDUPILOT_DECODE.get(custom_mode, FlightMode.UNKNOWN)
    return FlightMode.UNKNOWN


def offboard_mode(autopilot: AutopilotKind) -> FlightMode:
    """The mode in which this autopilot follows SET_ATTITUDE_TARGET with a local position.

    PX4: OFFBOARD. ArduPilot: GUIDED (GUIDED_NOGPS has no LOCAL_POSITION_NED, docs/mavlink.md).
    """
    return FlightMode.OFFBOARD if autopilot is AutopilotKind.PX4 else FlightMode.GUIDED


_PX4_MAIN_NAMES = {PX4_MAIN_MANUAL: "MANUAL", PX4_MAIN_ALTCTL: "ALTCTL", PX4_MAIN_POSCTL: "POSCTL",
                   PX4_MAIN_AUTO: "AUTO", PX4_MAIN_ACRO: "ACRO", PX4_MAIN_OFFBOARD: "OFFBOARD",
                   PX4_MAIN_STABILIZED: "STABILIZED"}
_PX4_AUTO_NAMES = {1: "READY", PX4_SUB_AUTO_TAKEOFF: "TAKEOFF", PX4_SUB_AUTO_LOITER: "LOITER",
                   PX4_SUB_AUTO_MISSION: "MISSION", PX4_SUB_AUTO_RTL: "RTL",
                   PX4_SUB_AUTO_LAND: "LAND", 8: "FOLLOW_TARGET", 9: "PRECLAND"}
_COPTER_NAMES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER",
                 6: "RTL", 7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
                 15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
                 20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW",
                 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE"}


def mode_label(autopilot: AutopilotKind | None, custom_mode: int) -> str:
    """The autopilot's own name for HEARTBEAT.custom_mode, as its ground station shows it
    (PX4 'AUTO.RTL', 'POSCTL'; ArduPilot 'RTL', 'LOITER'), or the number when unknown."""
    custom_mode = int(custom_mode)
    if autopilot is AutopilotKind.PX4:
        main = (custom_mode >> 16) & 0xFF
        sub = (custom_mode >> 24) & 0xFF
        name = _PX4_MAIN_NAMES.get(main)
        if name is None:
            return f"PX4 mode {main}/{sub}"
        if main == PX4_MAIN_AUTO:
            return f"AUTO.{_PX4_AUTO_NAMES.get(sub, str(sub))}"
        return name
    if autopilot is AutopilotKind.ARDUPILOT:
        return _COPTER_NAMES.get(custom_mode, f"mode {custom_mode}")
    return f"mode {custom_mode}"
