"""Connect-and-inspect: what a vehicle says about itself, read without arming or changing it.

`observe` runs on an open `Link` whose stream is recorded in a .tlog: it reads the parameters of
`readiness.PARAM_RULES` and the hover thrust, asks (MAV_CMD_REQUEST_MESSAGE) for
AUTOPILOT_VERSION and the estimator's status message, and measures the telemetry rate twice: as the
vehicle sends it unasked, then after asking for position + attitude at the rate `fly` asks for
(SET_MESSAGE_INTERVAL; volatile, it is what `fly` does first; skipped with ``passive``). The only
things sent are those reads, those requests and the companion HEARTBEAT.

The messages the link itself does not decode (AUTOPILOT_VERSION, SYS_STATUS, EKF_STATUS_REPORT,
ESTIMATOR_STATUS) are read back from the recording once the link is closed (`read_tlog`), and
`summarise` turns observation + recording into an `Inspection`.
"""

from __future__ import annotations

import asyncio
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asmc_offboard.errors import CommandRejected, LinkTimeout
from asmc_offboard.flight.readiness import (
    HOVER_PARAM,
    PARAM_RULES,
    ParamCheck,
    Verdict,
    check_params,
)
from asmc_offboard.link.base import Link
from asmc_offboard.link.modes import AutopilotKind

MAV_CMD_REQUEST_MESSAGE = 512
MSG_AUTOPILOT_VERSION, MSG_EKF_STATUS_REPORT, MSG_ESTIMATOR_STATUS, MSG_SYS_STATUS = 148, 193, 230, 1
ESTIMATOR_MESSAGE = {AutopilotKind.PX4: MSG_ESTIMATOR_STATUS,
                     AutopilotKind.ARDUPILOT: MSG_EKF_STATUS_REPORT}
# EKF_STATUS_FLAGS / ESTIMATOR_STATUS_FLAGS (same low bits): attitude, horizontal and vertical
# velocity, relative horizontal position, absolute vertical position: what a local-position flight
# needs; 1024 EKF_UNINITIALIZED (ArduPilot)
ESTIMATOR_NEEDED = 1 | 2 | 4 | 8 | 32
EKF_UNINITIALIZED = 1024
SENSOR_GPS, SENSOR_PREARM = 0x20, 0x10000000  # MAV_SYS_STATUS_SENSOR bits
FIRMWARE_TYPES = {255: "", 192: "-rc", 128: "-beta", 64: "-alpha", 0: "-dev"}
POSITION_MESSAGES = ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "ATTITUDE", "HEARTBEAT")


@dataclass(frozen=True)
class Window:
    """A measuring interval in wall time (time.time(), the tlog's clock) and the complete
    position + attitude samples the link assembled in it."""

    start_s: float
    end_s: float
    samples: int

    @property
    def rate_hz(self) -> float:
        return self.samples / max(self.end_s - self.start_s, 1e-6)


@dataclass
class Observation:
    """What `observe` saw live, before the recording is read."""

    url: str
    autopilot: AutopilotKind
    system: int
    component: int
    mode: str
    armed: bool
    landed_state: str
    params: dict[str, float]
    requests: dict[int, str]  # message id -> "ok" or why the request failed
    unasked: Window
    asked: Window | None
    asked_rate_hz: float
    link_signed: bool


async def _read_params(link: Link, names: list[str], timeout_s: float) -> dict[str, float]:
    """The parameters that answered within timeout_s (read concurrently: one wait for all)."""
    async def one(name: str) -> tuple[str, float | None]:
        try:
            return name, float(await link.get_param(name, timeout_s))
        except (LinkTimeout, CommandRejected, ValueError):
            return name, None
    got = await asyncio.gather(*(one(n) for n in names))
    return {n: v for n, v in got if v is not None}


async def _request(link: Link, msg_id: int, timeout_s: float) -> str:
    try:
        await link.command_long(MAV_CMD_REQUEST_MESSAGE, (float(msg_id),), timeout_s)
        return "ok"
    except CommandRejected as exc:
        return exc.result_name or str(exc)
    except LinkTimeout:
        return "no answer"


async def _window(link: Link, duration_s: float) -> Window:
    n0, t0 = link.stats().telemetry_samples, time.time()
    await asyncio.sleep(duration_s)
    return Window(t0, time.time(), link.stats().telemetry_samples - n0)


async def observe(link: Link, rate_hz: float, passive: bool, window_s: float = 2.0,
                  ready_wait_s: float = 10.0, timeout_s: float = 2.0) -> Observation:
    """Everything `inspect` asks for live (module docstring); bounded by about
    2 windows + ready_wait_s + the parameter and request timeouts."""
    kind = link.autopilot
    names = [HOVER_PARAM[kind]] + [n for n, _ in PARAM_RULES[kind] if n != HOVER_PARAM[kind]]
    params_task = asyncio.ensure_future(_read_params(link, names, timeout_s))
    unasked = await _window(link, window_s)
    requests = {}
    for msg_id in (MSG_AUTOPILOT_VERSION, ESTIMATOR_MESSAGE[kind], MSG_SYS_STATUS):
        requests[msg_id] = await _request(link, msg_id, timeout_s)  # one REQUEST_MESSAGE at a time
    asked = None
    if not passive:
        await link.request_telemetry(rate_hz, timeout_s)
        deadline = time.monotonic() + ready_wait_s
        first = link.stats().telemetry_samples
        while link.stats().telemetry_samples <= first + 1 and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        asked = await _window(link, window_s)
    params = await params_task
    tel = link.latest_telemetry()
    return Observation(
        url=link.url, autopilot=kind, system=link.target_system,
        component=link.target_component, mode=link.current_mode().name, armed=link.is_armed(),
        landed_state=tel.landed_state.name if tel is not None else "UNDEFINED",
        params=params, requests=requests, unasked=unasked, asked=asked, asked_rate_hz=rate_hz,
        link_signed=link.stats().signed)


# --- the recording ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Record:
    """One message of the .tlog: its wall time, the parsed message and whether it was signed."""

    wall_s: float
    msg: Any
    signed: bool


def _packet_length(buf: bytes, at: int) -> int:
    """Bytes of the MAVLink packet starting at buf[at] (0 if it is not one)."""
    if at + 3 > len(buf):
        return 0
    if buf[at] == 0xFD:
        return 12 + buf[at + 1] + (13 if buf[at + 2] & 0x01 else 0)
    if buf[at] == 0xFE:
        return 8 + buf[at + 1]
    return 0


def read_tlog(path: str | Path) -> Iterator[Record]:
    """The messages of a .tlog (8-byte big-endian µs wall time + one raw packet per record)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    data = Path(path).read_bytes()
    at = 0
    while at + 8 < len(data):
        (stamp_us,) = struct.unpack_from(">Q", data, at)
        n = _packet_length(data, at + 8)
        if n == 0:
            return
        packet = data[at + 8: at + 8 + n]
        at += 8 + n
        for msg in parser.parse_buffer(packet) or []:
            if msg.get_type() != "BAD_DATA":
                yield Record(stamp_us / 1e6, msg, packet[0] == 0xFD and bool(packet[2] & 0x01))


@dataclass
class Inspection:
    """The result of inspecting one vehicle: facts, one verdict per concern, and the sentences
    that explain them (what `asmc-offboard inspect` prints, or dumps with --json)."""

    url: str
    autopilot: str
    version: str
    system: int
    component: int
    mode: str
    armed: bool
    landed_state: str
    estimator: Verdict
    estimator_note: str
    hover_param: str
    hover_thrust: float | None
    telemetry: Verdict
    telemetry_note: str
    rates_hz: dict[str, dict[str, float]]
    signing: Verdict
    signing_note: str
    params: list[ParamCheck] = field(default_factory=list)

    def verdicts(self) -> list[Verdict]:
        return [self.estimator, self.telemetry, self.signing, *(p.verdict for p in self.params)]

    @property
    def ready(self) -> bool:
        """No concern that `fly` would refuse or fly wrong on."""
        return Verdict.FIX not in self.verdicts()


def version_text(msg: Any | None) -> str:
    """AUTOPILOT_VERSION.flight_sw_version (major.minor.patch, release type) and git hash."""
    if msg is None:
        return "unknown (no AUTOPILOT_VERSION)"
    v = int(msg.flight_sw_version)
    text = f"{v >> 24 & 0xFF}.{v >> 16 & 0xFF}.{v >> 8 & 0xFF}"
    text += FIRMWARE_TYPES.get(v & 0xFF, f"-type{v & 0xFF}")
    custom = bytes(int(b) & 0xFF for b in msg.flight_custom_version).rstrip(b"\x00")
    if custom and all(32 < b < 127 for b in custom):
        text += f" ({custom.decode('ascii')})"
    elif custom:
        text += f" ({custom.hex()})"
    return text


def _rates(records: list[Record], system: int, window: Window | None) -> dict[str, float]:
    if window is None:
        return {}
    counts = dict.fromkeys(POSITION_MESSAGES, 0)
    for r in records:
        name = r.msg.get_type()
        if name in counts and r.msg.get_srcSystem() == system and \
                window.start_s <= r.wall_s <= window.end_s:
            counts[name] += 1
    span = max(window.end_s - window.start_s, 1e-6)
    return {name: round(n / span, 1) for name, n in counts.items()}


def _last(records: list[Record], system: int, name: str) -> Any | None:
    found = None
    for r in records:
        if r.msg.get_type() == name and r.msg.get_srcSystem() == system:
            found = r.msg
    return found


def _estimator(obs: Observation, records: list[Record], rates: dict[str, float]
               ) -> tuple[Verdict, str]:
    """Ready when local position arrives and whatever status the vehicle sends agrees."""
    pos_hz = rates.get("LOCAL_POSITION_NED", 0.0)
    parts = [f"local position {pos_hz:.1f} Hz" if pos_hz > 0 else "no local position"]
    ok = pos_hz > 0
    status = _last(records, obs.system, "EKF_STATUS_REPORT") or \
        _last(records, obs.system, "ESTIMATOR_STATUS")
    if status is not None:
        flags = int(status.flags)
        good = flags & ESTIMATOR_NEEDED == ESTIMATOR_NEEDED and not flags & EKF_UNINITIALIZED
        parts.append(f"{status.get_type()} flags 0x{flags:04x} {'ok' if good else 'not ready'}")
        ok = ok and good
    sys_status = _last(records, obs.system, "SYS_STATUS")
    if sys_status is not None and int(sys_status.onboard_control_sensors_present) & SENSOR_PREARM:
        healthy = bool(int(sys_status.onboard_control_sensors_health) & SENSOR_PREARM)
        parts.append("pre-arm checks " + ("pass" if healthy else "fail"))
        ok = ok and healthy
    verdict = Verdict.OK if ok else Verdict.WARN
    return verdict, ("ready: " if ok else "not ready: ") + ", ".join(parts)


def _telemetry(obs: Observation) -> tuple[Verdict, str]:
    note = f"unasked {obs.unasked.rate_hz:.1f} Hz"
    if obs.asked is None:
        return Verdict.INFO, note + " (--passive: no rate asked for)"
    got = obs.asked.rate_hz
    note += f"; asked {obs.asked_rate_hz:g} Hz, got {got:.1f} Hz (position + attitude)"
    return (Verdict.OK if got >= 0.8 * obs.asked_rate_hz else Verdict.WARN), note


def _signing(obs: Observation, records: list[Record]) -> tuple[Verdict, str]:
    beats = [r for r in records if r.msg.get_type() == "HEARTBEAT"
             and r.msg.get_srcSystem() == obs.system and r.msg.get_srcComponent() == obs.component]
    signed = sum(r.signed for r in beats)
    if obs.link_signed:
        return Verdict.OK, f"on: this link signs; {signed} of {len(beats)} HEARTBEATs signed"
    if signed:
        return Verdict.FIX, (f"the vehicle signs ({signed} of {len(beats)} HEARTBEATs): "
                             "fly needs --signing-key FILE")
    return Verdict.OK, f"off: {len(beats)} unsigned HEARTBEATs, none signed"


def summarise(obs: Observation, records: list[Record]) -> Inspection:
    """Observation + the recorded messages -> the `Inspection` (verdicts and sentences)."""
    rates = {"unasked": _rates(records, obs.system, obs.unasked),
             "asked": _rates(records, obs.system, obs.asked)}
    est, est_note = _estimator(obs, records, rates["asked"] or rates["unasked"])
    tel, tel_note = _telemetry(obs)
    sig, sig_note = _signing(obs, records)
    hover = HOVER_PARAM[obs.autopilot]
    params = check_params(obs.autopilot, obs.params)
    return Inspection(
        url=obs.url, autopilot=obs.autopilot.value,
        version=version_text(_last(records, obs.system, "AUTOPILOT_VERSION")),
        system=obs.system, component=obs.component, mode=obs.mode, armed=obs.armed,
        landed_state=obs.landed_state, estimator=est, estimator_note=est_note,
        hover_param=hover, hover_thrust=obs.params.get(hover), telemetry=tel,
        telemetry_note=tel_note, rates_hz=rates, signing=sig, signing_note=sig_note,
        params=params)
