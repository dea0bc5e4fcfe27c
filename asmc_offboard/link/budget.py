"""Link budget of a serial MAVLink link: which telemetry / setpoint rate a baud rate can carry.

Pure math, no I/O. A UART sends ``baud / 10`` bytes per second each way (8N1: start bit, 8 data
bits, stop bit). The control loop needs, per telemetry sample, one LOCAL_POSITION_NED and one
ATTITUDE_QUATERNION down and one SET_ATTITUDE_TARGET up; the autopilot's other streams on this link
(HEARTBEAT 1 Hz, SYS_STATUS and EXTENDED_SYS_STATE 2 Hz each, what `Link.request_telemetry` asks for)
and the companion's HEARTBEAT (1 Hz up) share the wire. A plan keeps the loop's traffic plus those
streams inside ``usable_fraction`` (default 60 %) of each direction, leaving the rest for command
acks, parameters, status texts and bursts (a full wire queues bytes, and queued bytes are latency).

Wire sizes are MAVLink 2 frames: a 10-byte header, the payload at its full length (extension fields
included; MAVLink 2 strips trailing zero bytes, so a real frame is at most this long) and a 2-byte
CRC, plus a 13-byte signature when the link is signed::

    LOCAL_POSITION_NED   28 B payload -> 40 B   (53 signed)
    ATTITUDE_QUATERNION  48 B payload -> 60 B   (73 signed; 44 B when repr_offset_q is zero)
    SET_ATTITUDE_TARGET  39 B payload -> 51 B   (64 signed)
    HEARTBEAT             9 B payload -> 21 B   (34 signed)

    57600 baud:  5760 B/s; 60 % = 3456 B/s - 159 B/s of other streams -> 32 samples/s (100 B each)
    921600 baud: 92160 B/s; 60 % = 55296 B/s                         -> 551 samples/s

`plan_link` chooses the rate (the requested one, lowered to what fits) and says whether it can
carry the control loop (at least ``min_control_rate_hz``, which comes from the controller's gains,
`asmc_offboard.flight.pilot.min_control_rate_hz`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from asmc_offboard.link.urls import parse_url

BITS_PER_BYTE = 10  # 8N1
HEADER_BYTES = 10  # MAVLink 2: magic, len, incompat, compat, seq, sysid, compid, msgid (3)
CRC_BYTES = 2
SIGNATURE_BYTES = 13  # link id (1) + timestamp (6) + signature (6)
DEFAULT_USABLE_FRACTION = 0.6

# full MAVLink 2 payload lengths (extensions included) of the messages the loop uses
PAYLOAD_BYTES: dict[str, int] = {
    "HEARTBEAT": 9,
    "SYS_STATUS": 43,
    "EXTENDED_SYS_STATE": 2,
    "LOCAL_POSITION_NED": 28,
    "ATTITUDE_QUATERNION": 48,
    "SET_ATTITUDE_TARGET": 39,
}
SAMPLE_MESSAGES = ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION")  # one telemetry sample
SETPOINT_MESSAGES = ("SET_ATTITUDE_TARGET",)  # one setpoint
# the autopilot's other streams on this link [Hz] (Link.request_telemetry) and the companion's own
OTHER_DOWNLINK_HZ: dict[str, float] = {"HEARTBEAT": 1.0, "SYS_STATUS": 2.0,
                                       "EXTENDED_SYS_STATE": 2.0}
OTHER_UPLINK_HZ: dict[str, float] = {"HEARTBEAT": 1.0}


def frame_bytes(message: str, signed: bool = False) -> int:
    """Bytes on the wire of one MAVLink 2 frame of ``message`` (e.g. 'LOCAL_POSITION_NED')."""
    if message not in PAYLOAD_BYTES:
        raise ValueError(f"no wire size for {message!r}; known: {', '.join(sorted(PAYLOAD_BYTES))}")
    return HEADER_BYTES + PAYLOAD_BYTES[message] + CRC_BYTES + (SIGNATURE_BYTES if signed else 0)


def sample_bytes(signed: bool = False) -> int:
    """Bytes of one telemetry sample (position + attitude) on the downlink."""
    return sum(frame_bytes(m, signed) for m in SAMPLE_MESSAGES)


def setpoint_bytes(signed: bool = False) -> int:
    """Bytes of one setpoint on the uplink."""
    return sum(frame_bytes(m, signed) for m in SETPOINT_MESSAGES)


def stream_bytes_s(rates_hz: dict[str, float], signed: bool = False) -> float:
    """Bytes per second of a set of streams {message: rate Hz}."""
    return sum(frame_bytes(m, signed) * hz for m, hz in rates_hz.items())


def bytes_per_s(baud: int) -> float:
    """What a UART at ``baud`` carries each way (8N1)."""
    return baud / BITS_PER_BYTE


def serial_baud(url: str) -> int | None:
    """The baud rate of a serial connection URL, None for UDP / TCP (`link.urls.parse_url`).

    ``/dev/ttyACM0,921600`` -> 921600, ``/dev/ttyUSB0`` -> 115200 (the transport's default),
    ``COM3,57600``, ``pymavlink+/dev/ttyS1,57600``, ``mavsdk+serial:///dev/ttyACM0:921600`` or
    ``serial:///dev/ttyACM0:921600`` (MAVSDK's form, a MAVSDK link's own url; its default
    57600). ValueError for a serial URL whose baud is not a positive integer."""
    u = url.strip()
    if u.lower().startswith("serial://"):  # MAVSDK's form (the MAVSDK link's own url)
        u = "mavsdk+" + u
    try:
        parsed = parse_url(u)
    except ValueError:
        return None  # no backend's URL, so no serial link
    return parsed.baud


@dataclass(frozen=True)
class LinkPlan:
    """The rates a serial link carries and the one chosen (see `plan_link`)."""

    baud: int
    signed: bool
    usable_fraction: float
    wire_bytes_s: float  # each way
    sample_bytes: int  # per telemetry sample (down)
    setpoint_bytes: int  # per setpoint (up)
    other_downlink_bytes_s: float
    other_uplink_bytes_s: float
    max_telemetry_hz: float  # what fits the downlink
    max_setpoint_hz: float  # what fits the uplink
    requested_hz: float
    rate_hz: float  # chosen: telemetry = setpoint = control rate
    min_control_rate_hz: float

    @property
    def carries_loop(self) -> bool:
        return self.rate_hz >= self.min_control_rate_hz

    @property
    def downlink_load(self) -> float:
        """Fraction of the downlink used at the chosen rate."""
        return (self.rate_hz * self.sample_bytes + self.other_downlink_bytes_s) / self.wire_bytes_s

    @property
    def uplink_load(self) -> float:
        """Fraction of the uplink used at the chosen rate."""
        return (self.rate_hz * self.setpoint_bytes + self.other_uplink_bytes_s) / self.wire_bytes_s

    def describe(self) -> str:
        """One line for the user: the link, what fits, what was chosen."""
        lowered = " (lowered to fit)" if self.rate_hz < self.requested_hz else ""
        return (f"serial link {self.baud} baud{' signed' if self.signed else ''}: "
                f"{self.wire_bytes_s:.0f} B/s each way; fits {self.max_telemetry_hz:.1f} "
                f"samples/s down ({self.sample_bytes} B each) and {self.max_setpoint_hz:.1f} "
                f"setpoints/s up ({self.setpoint_bytes} B) in {self.usable_fraction:.0%}; "
                f"telemetry and setpoints at {self.rate_hz:g} Hz{lowered} "
                f"(requested {self.requested_hz:g}, loop needs >= {self.min_control_rate_hz:.0f});"
                f" load {self.downlink_load:.0%} down, {self.uplink_load:.0%} up")

    def refusal(self, why_min: str = "") -> str:
        """Why this link cannot carry the loop, naming the baud rate and the rates
        (``why_min``: where the loop's minimum rate comes from, appended in parentheses)."""
        need_baud = required_baud(self.min_control_rate_hz, self.signed, self.usable_fraction,
                                  self.other_downlink_bytes_s, self.other_uplink_bytes_s)
        why = f" ({why_min})" if why_min else ""
        return (f"a {self.baud}-baud serial link carries at most {self.rate_hz:g} telemetry "
                f"samples/s with a setpoint each{' (signed)' if self.signed else ''} inside "
                f"{self.usable_fraction:.0%} of its {self.wire_bytes_s:.0f} B/s, but the control "
                f"loop needs >= {self.min_control_rate_hz:.0f} Hz{why}: not arming. Use a link of "
                f">= {need_baud} baud, or a level or controller whose gains allow a slower loop")


def plan_link(baud: int, requested_hz: float, min_control_rate_hz: float, signed: bool = False,
              usable_fraction: float = DEFAULT_USABLE_FRACTION,
              other_downlink_bytes_s: float | None = None,
              other_uplink_bytes_s: float | None = None) -> LinkPlan:
    """The telemetry / setpoint rate a ``baud``-rate link carries for this loop.

    The rate is ``requested_hz`` lowered to the largest whole number of Hz that fits both the
    downlink (samples + the autopilot's other streams) and the uplink (setpoints + the companion
    heartbeat) inside ``usable_fraction`` of ``baud / 10`` bytes/s; ``carries_loop`` says whether
    it is at least ``min_control_rate_hz``."""
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise ValueError(f"baud = {baud!r}: allowed a positive integer (e.g. 57600, 921600)")
    if not (math.isfinite(requested_hz) and requested_hz > 0):
        raise ValueError(f"requested_hz = {requested_hz!r}: allowed a positive number")
    if not (math.isfinite(min_control_rate_hz) and min_control_rate_hz >= 0):
        raise ValueError(f"min_control_rate_hz = {min_control_rate_hz!r}: allowed >= 0")
    if not 0.0 < usable_fraction <= 1.0:
        raise ValueError(f"usable_fraction = {usable_fraction!r}: allowed (0, 1]")
    down_other = (stream_bytes_s(OTHER_DOWNLINK_HZ, signed) if other_downlink_bytes_s is None
                  else float(other_downlink_bytes_s))
    up_other = (stream_bytes_s(OTHER_UPLINK_HZ, signed) if other_uplink_bytes_s is None
                else float(other_uplink_bytes_s))
    wire = bytes_per_s(baud)
    budget = usable_fraction * wire
    s_bytes, sp_bytes = sample_bytes(signed), setpoint_bytes(signed)
    max_tel = max(0.0, (budget - down_other) / s_bytes)
    max_sp = max(0.0, (budget - up_other) / sp_bytes)
    fits = math.floor(min(max_tel, max_sp))
    rate = float(min(requested_hz, fits))
    return LinkPlan(baud=baud, signed=signed, usable_fraction=usable_fraction, wire_bytes_s=wire,
                    sample_bytes=s_bytes, setpoint_bytes=sp_bytes,
                    other_downlink_bytes_s=down_other, other_uplink_bytes_s=up_other,
                    max_telemetry_hz=max_tel, max_setpoint_hz=max_sp, requested_hz=requested_hz,
                    rate_hz=rate, min_control_rate_hz=min_control_rate_hz)


STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 921600, 1500000,
                  2000000, 3000000)


def required_baud(rate_hz: float, signed: bool = False,
                  usable_fraction: float = DEFAULT_USABLE_FRACTION,
                  other_downlink_bytes_s: float | None = None,
                  other_uplink_bytes_s: float | None = None) -> int:
    """The smallest standard baud rate whose plan carries ``rate_hz`` (the last one if none)."""
    for baud in STANDARD_BAUDS:
        plan = plan_link(baud, rate_hz, rate_hz, signed, usable_fraction, other_downlink_bytes_s,
                         other_uplink_bytes_s)
        if plan.carries_loop:
            return baud
    return STANDARD_BAUDS[-1]


