"""MAVSDK-Python (>= 4, native core) backend of `Link`: ``pip install asmc-offboard[mavsdk]``.

How it maps the interface onto MAVSDK (docs/mavlink.md):

* Connection: ``Mavsdk(Configuration.create_manual(sysid, 191, True))`` +
  ``add_any_connection(url)`` + ``first_autopilot(timeout_s)``; the autopilot kind comes from
  ``System.autopilot_type()``. URLs are MAVSDK's (``udpin://HOST:PORT``, ``tcpout://HOST:PORT``,
  ``serial:///dev/ttyACM0:921600``); ``udpin:HOST:PORT``-style and ``tcp://`` are translated.
* Telemetry and acks: ``MavlinkDirect.subscribe_message("")`` (every message as JSON), fed
  to the same `TelemetryAssembler` as the pymavlink backend, so time stamps and frames are
  identical. Commands: ``MavlinkDirect.send_command`` (MAVSDK retransmits). Parameters:
  PARAM_REQUEST_READ / PARAM_SET sent through MavlinkDirect and decoded by
  `asmc_offboard.link.params` (not the Param plugin: its blocking calls cannot be cancelled).
* Setpoints: the Offboard plugin (``set_attitude`` in NED degrees, ``set_attitude_rate`` in
  FRD deg/s, ``set_position_velocity_acceleration_ned`` for ``--controller autopilot`` on PX4;
  refused for ArduPilot, see `MavsdkLink.position_target_refusal`). Entering OFFBOARD (PX4) / GUIDED (ArduPilot) is ``Offboard.start()``.
* Watchdog: after ``Offboard.start()`` MAVSDK re-sends the last setpoint at 20 Hz by itself,
  even if our control loop has died. A task checks every 50 ms; if the caller has not sent a
  setpoint for ``stall_timeout_s`` (configs/offboard.yaml ``mavsdk_stall_timeout_s``), or
  reported itself unhealthy, it calls ``Offboard.stop()`` (the vehicle goes to Hold) and counts
  ``watchdog_trips``. A link opened without a stall timeout (inspect, signing) refuses to
  enter offboard at all.

Known limits: MAVSDK's core sends its own HEARTBEAT (type GENERIC, component 191) that this
backend cannot pause; the companion HEARTBEAT of docs/mavlink.md (ONBOARD_CONTROLLER) is sent in addition,
only while healthy. MAVSDK does not expose parse errors, so ``LinkStats.rx_bad`` and
``rx_lost`` are -1. The .tlog holds the received messages re-encoded by pymavlink (their
sequence numbers renumbered) and the commands/heartbeats this backend sent; setpoints that
MAVSDK's core transmits are not in it.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import struct
import time
from collections.abc import Callable, Sequence
from typing import Any, ClassVar

try:
    from mavsdk.asyncio import Autopilot, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.logging import LogLevel, log_subscribe
    from mavsdk.plugins.mavlink_direct import MavlinkMessage
    from mavsdk.plugins.offboard import (
        AccelerationNed,
        Attitude,
        AttitudeRate,
        PositionNedYaw,
        VelocityNedYaw,
    )
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "the MAVSDK link backend needs MAVSDK-Python >= 4 (native core): "
        "pip install asmc-offboard[mavsdk]"
    ) from exc

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard import frames
from asmc_offboard.errors import (
    CommandRejected,
    LinkTimeout,
    SetpointUnsupported,
    SigningRequired,
)
from asmc_offboard.link.base import (
    COMPANION_COMPONENT_ID,
    COMPANION_HEARTBEAT_PERIOD_S,
    DEFAULT_COMMAND_TIMEOUT_S,
    MOTOR_COUNT,
    CommandAck,
    autopilot_mismatch,
    check_finite,
    check_thrust_norm,
)
from asmc_offboard.link.modes import AutopilotKind, FlightMode, ModeCommand, offboard_mode
from asmc_offboard.link.params import param_id_str
from asmc_offboard.link.plausibility import PlausibilityLimits
from asmc_offboard.link.shared import BackendBase
from asmc_offboard.link.signing import SigningConfig
from asmc_offboard.link.tlog import TlogWriter
from asmc_offboard.link.urls import parse_url
from asmc_offboard.link.wire import (
    position_target_ned,
    result_name,
)

log = logging.getLogger(__name__)
WATCHDOG_PERIOD_S = 0.05
INFLIGHT_CLOSE_WAIT_S = 8.0  # MAVSDK gives up on an unanswered command after about 5 s
_MAVSDK_LOG_LEVELS = {
    LogLevel.DEBUG: logging.DEBUG,
    LogLevel.INFO: logging.DEBUG,
    LogLevel.WARN: logging.WARNING,
    LogLevel.ERROR: logging.ERROR,
}


def _route_mavsdk_logs(level: Any, message: str, file: str | None, line: int) -> bool:
    log.log(_MAVSDK_LOG_LEVELS.get(level, logging.INFO), "mavsdk: %s", message)
    return True  # suppress MAVSDK's own coloured stderr output


_logs_routed = False


def _route_logs_once() -> None:
    """Subscribe our log router once per process. Never again: each log_subscribe call swaps
    the C callback and frees the previous ctypes thunk, which a MAVSDK thread may be inside."""
    global _logs_routed
    if not _logs_routed:
        log_subscribe(_route_mavsdk_logs)
        _logs_routed = True


class MavsdkLink(BackendBase):
    """`Link` over MAVSDK-Python's native core. Create with `open_link` / `Link.connect`."""

    def __init__(
        self,
        url: str,
        mavsdk: Any,
        system: Any,
        autopilot: AutopilotKind,
        system_id: int,
        source_system: int,
        tlog: TlogWriter | None,
        healthy: bool,
        stall_timeout_s: float | None,
        plausibility: PlausibilityLimits | None = None,
        component_id: int = 1,
    ) -> None:
        self.url = url
        self.autopilot = autopilot
        self.target_system = system_id
        self.target_component = component_id
        self._mavsdk = mavsdk
        self._system = system
        self._source_system = source_system
        self._direct = MavlinkDirectAsync(system)
        self._offboard = OffboardAsync(system)
        self._tlog = tlog
        self._healthy = bool(healthy)
        # None: opened for no flight (inspect, signing): offboard is refused, see _request_mode
        self.stall_timeout_s = stall_timeout_s
        self._init_shared(plausibility)
        self._tel.autopilot = autopilot
        self._offboard_started = False
        self._last_setpoint_s = -math.inf
        self.watchdog_trips = 0
        self.tlog_skipped = 0
        self.rx_invalid = 0  # messages dropped for bad content (wire errors are not visible)
        self._inflight: set[asyncio.Future[Any]] = set()
        self._tlog_mav = mavlink2.MAVLink(None)
        self._tasks: list[asyncio.Task[None]] = []
        self._closed = False

    def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._tasks = [
            loop.create_task(self._receive_loop()),
            loop.create_task(self._heartbeat_loop()),
            loop.create_task(self._watchdog_loop()),
        ]

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._offboard_started:
            await self._stop_offboard("link closing")
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        # MAVSDK's blocking calls run in executor threads that cannot be cancelled; destroying
        # the plugins under them can hang them for good (and asyncio.run waits for them).
        if self._inflight:
            await asyncio.wait(self._inflight, timeout=INFLIGHT_CLOSE_WAIT_S)
        for plugin in (self._direct, self._offboard):
            plugin.destroy()
        self._mavsdk.destroy()
        if self._tlog is not None:
            self._tlog.close()

    def _track(self, coro: Any) -> asyncio.Future[Any]:
        """Run a MAVSDK call as a task that survives our timeout (its thread does anyway),
        so `close` can wait for it before destroying the plugins."""
        task = asyncio.ensure_future(coro)
        self._inflight.add(task)
        task.add_done_callback(self._inflight.discard)
        task.add_done_callback(lambda t: t.cancelled() or t.exception())  # mark as retrieved
        return asyncio.shield(task)

    # --- receive ------------------------------------------------------------------------------
    async def _receive_loop(self) -> None:
        async for msg in self._direct.subscribe_message(""):
            rx_s = time.monotonic()
            try:
                self._on_message(msg, rx_s)
            except (ValueError, KeyError, TypeError, OverflowError) as exc:
                # malformed JSON or meaningless values (NaN pose, zero quaternion)
                self.rx_invalid += 1
                log.debug("dropped %s: %s", getattr(msg, "message_name", "?"), exc)

    def _on_message(self, msg: Any, rx_s: float) -> None:
        self._count_rx(rx_s)
        name = msg.message_name
        fields = json.loads(msg.fields_json)
        if self._tlog is not None:
            self._record(name, fields, msg.system_id, msg.component_id)
        if msg.system_id != self.target_system:
            return
        handler = self._HANDLERS.get(name)
        if handler is not None:
            handler(self, fields, msg.component_id, rx_s)

    def _on_heartbeat(self, fields: dict[str, Any], component: int, rx_s: float) -> None:
        if component == self.target_component:
            self._tel.on_heartbeat(fields["base_mode"], fields["custom_mode"], rx_s)

    def _on_local_position(self, fields: dict[str, Any], component: int, rx_s: float) -> None:
        self._tel.on_local_position_ned(
            fields["time_boot_ms"],
            (fields["x"], fields["y"], fields["z"]),
            (fields["vx"], fields["vy"], fields["vz"]),
            rx_s,
        )

    def _on_attitude_quaternion(self, fields: dict[str, Any], component: int,
                                rx_s: float) -> None:
        self._tel.on_attitude_quaternion(
            fields["time_boot_ms"],
            (fields["q1"], fields["q2"], fields["q3"], fields["q4"]),
            (fields["rollspeed"], fields["pitchspeed"], fields["yawspeed"]),
            rx_s,
        )

    def _on_attitude(self, fields: dict[str, Any], component: int, rx_s: float) -> None:
        self._tel.on_attitude_euler(
            fields["time_boot_ms"],
            (fields["roll"], fields["pitch"], fields["yaw"]),
            (fields["rollspeed"], fields["pitchspeed"], fields["yawspeed"]),
            rx_s,
        )

    def _on_extended_sys_state(self, fields: dict[str, Any], component: int,
                               rx_s: float) -> None:
        self._tel.on_landed_state(fields["landed_state"])

    def _on_servo_output_raw(self, fields: dict[str, Any], component: int,
                             rx_s: float) -> None:
        if component == self.target_component and int(fields.get("port", 0)) == 0:
            self._tel.on_servo_output_raw(
                tuple(int(fields[f"servo{i}_raw"]) for i in range(1, MOTOR_COUNT + 1)), rx_s)

    def _on_odometry(self, fields: dict[str, Any], component: int, rx_s: float) -> None:
        # the autopilot's own estimate only (a visual-odometry companion sends ODOMETRY too)
        if component == self.target_component:
            self._tel.on_estimator_reset_counter(fields.get("reset_counter"),
                                                 fields["time_usec"] / 1e6)

    def _on_statustext(self, fields: dict[str, Any], component: int, rx_s: float) -> None:
        text = fields.get("text", "")
        self._tel.on_statustext(int(fields.get("severity", 6)),
                                text if isinstance(text, str) else param_id_str(text), rx_s)

    def _on_param_value(self, fields: dict[str, Any], component: int, rx_s: float) -> None:
        # JSON carries the float32 as a double; re-packing restores its bytes (except for
        # signalling-NaN patterns, which no PX4 parameter uses)
        self._on_param_bytes(param_id_str(fields["param_id"]),
                             struct.pack("<f", float(fields["param_value"])),
                             int(fields["param_type"]))

    # message name -> handler(self, fields, source component, receive time); as pymavlink's
    _HANDLERS: ClassVar[dict[str, Callable[..., None]]] = {
        "HEARTBEAT": _on_heartbeat,
        "LOCAL_POSITION_NED": _on_local_position,
        "ATTITUDE_QUATERNION": _on_attitude_quaternion,
        "ATTITUDE": _on_attitude,
        "EXTENDED_SYS_STATE": _on_extended_sys_state,
        "ODOMETRY": _on_odometry,
        "SERVO_OUTPUT_RAW": _on_servo_output_raw,
        "PARAM_VALUE": _on_param_value,
        "STATUSTEXT": _on_statustext,
    }

    def _record(self, name: str, fields: dict[str, Any], sysid: int, compid: int) -> None:
        cls = getattr(mavlink2, f"MAVLink_{name.lower()}_message", None)
        try:
            args = [
                fields[f].encode() if isinstance(fields.get(f), str) else fields[f]
                for f in cls.fieldnames
            ]  # type: ignore[union-attr]
            self._tlog_mav.srcSystem, self._tlog_mav.srcComponent = sysid, compid
            self._tlog.write(cls(*args).pack(self._tlog_mav))  # type: ignore[union-attr,misc]
        except Exception:  # noqa: BLE001 - a message pymavlink cannot re-encode is skipped
            self.tlog_skipped += 1

    # --- companion heartbeat and watchdog -----------------------------------------------------
    async def _send_direct(self, name: str, fields: dict[str, Any]) -> None:
        msg = MavlinkMessage(
            name,
            self._source_system,
            COMPANION_COMPONENT_ID,
            self.target_system,
            self.target_component,
            json.dumps(fields),
        )
        await self._direct.send_message(msg)
        self._tx += 1
        if self._tlog is not None:
            self._record(name, fields, self._source_system, COMPANION_COMPONENT_ID)

    async def _heartbeat_loop(self) -> None:
        hb = {
            "type": mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
            "autopilot": mavlink2.MAV_AUTOPILOT_INVALID,
            "base_mode": 0,
            "custom_mode": 0,
            "system_status": mavlink2.MAV_STATE_ACTIVE,
            "mavlink_version": 3,
        }
        while True:
            if self._healthy:
                try:
                    await self._send_direct("HEARTBEAT", hb)
                except Exception as exc:  # noqa: BLE001 - keep beating; the next may pass
                    log.debug("companion heartbeat not sent: %s", exc)
            await asyncio.sleep(COMPANION_HEARTBEAT_PERIOD_S)

    async def _watchdog_loop(self) -> None:
        while True:
            await asyncio.sleep(WATCHDOG_PERIOD_S)
            if not self._offboard_started:
                continue
            stalled = (self.stall_timeout_s is None
                       or time.monotonic() - self._last_setpoint_s > self.stall_timeout_s)
            if stalled or not self._healthy:
                self.watchdog_trips += 1
                await self._stop_offboard("control loop stalled" if stalled else "unhealthy")

    async def _stop_offboard(self, why: str) -> None:
        """Stop MAVSDK's 20 Hz re-sending (Offboard.stop also puts the vehicle in Hold)."""
        self._offboard_started = False
        routine = why == "link closing" or why.startswith("switching")
        level = logging.INFO if routine else logging.WARNING
        log.log(level, "stopping MAVSDK offboard: %s", why)
        try:
            await asyncio.wait_for(self._track(self._offboard.stop()), DEFAULT_COMMAND_TIMEOUT_S)
        except Exception as exc:  # noqa: BLE001 - the re-sending stops even if the ack fails
            log.warning("Offboard.stop did not confirm: %s", exc)

    def set_healthy(self, healthy: bool) -> None:
        self._healthy = bool(healthy)

    def _on_relinquish(self) -> None:
        # Not Offboard.stop(): it would command Hold over whoever took the vehicle. MAVSDK's
        # offboard plugin stops its own 20 Hz re-sending when a HEARTBEAT shows the vehicle out
        # of OFFBOARD (docs/mavlink.md); from here the watchdog and close() leave it alone.
        self._offboard_started = False

    # --- telemetry ----------------------------------------------------------------------------
    def _backend_counters(self) -> dict[str, Any]:
        # MAVSDK exposes no parse errors, sequence gaps or signing (LinkStats: -1 = not seen)
        # nor what mavsdk_server drops before it: its receive path is its own (docs/security.md);
        # and it pins no address, so there is nothing to re-pin (link/repin.py): mavsdk_server
        # sends to every address that has sent it MAVLink and takes messages from all of them,
        # so it follows a moved autopilot by itself, and a spoofer alike (docs/security.md)
        return {"rx_bad": -1, "rx_lost": -1, "rx_rejected": -1, "rx_spoofed": -1,
                "signed": False, "rx_overflow": -1,
                "io_errors": self._tlog.errors if self._tlog is not None else 0,
                "rx_interleaved": -1, "pinned_address": None,
                "repins": -1, "repin_conflicts": -1, "repin_parsed": -1, "repin_history": ()}

    # --- signing: MAVSDK-Python cannot sign (connect refuses a signing key) ---------------------
    @property
    def signing(self) -> SigningConfig | None:
        return None

    @property
    def vehicle_signs(self) -> bool:
        return False  # signatures are not visible through MAVSDK

    @property
    def supports_signing_setup(self) -> bool:
        return False

    def send_setup_signing(self, key: bytes, initial_timestamp: int) -> None:
        raise SigningRequired(f"{self.url}: the MAVSDK backend cannot sign; use a pymavlink URL")

    # --- commands -----------------------------------------------------------------------------
    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
    ) -> CommandAck:
        values = self._command_params(params)
        self._guard_command(f"command {command}")
        fields = {
            "target_system": self.target_system,
            "target_component": self.target_component,
            "command": int(command),
            "confirmation": 0,
            **{f"param{i + 1}": v for i, v in enumerate(values)},
        }
        msg = MavlinkMessage(
            "COMMAND_LONG",
            self._source_system,
            COMPANION_COMPONENT_ID,
            self.target_system,
            self.target_component,
            json.dumps(fields),
        )
        self._tx += 1
        try:
            ack = await asyncio.wait_for(self._track(self._direct.send_command(msg)), timeout_s)
        except TimeoutError:
            raise LinkTimeout(
                f"no COMMAND_ACK for command {command} within {timeout_s:.2f} s"
            ) from None
        except Exception as exc:  # MavlinkDirectError: MAVSDK gave up retransmitting
            raise LinkTimeout(f"no COMMAND_ACK for command {command}: {exc}") from exc
        if not ack.fields_json:
            raise LinkTimeout(f"no COMMAND_ACK for command {command} (MAVSDK gave up)")
        result = int(json.loads(ack.fields_json)["result"])
        return self._accepted(CommandAck(int(command), result, result_name(result)))

    async def _request_mode(self, mode: FlightMode, cmd: ModeCommand, timeout_s: float) -> None:
        """OFFBOARD / GUIDED through MAVSDK's offboard plugin (it owns the setpoint re-sending);
        any other mode by DO_SET_MODE, after stopping that re-sending."""
        if mode is offboard_mode(self.autopilot):
            if self.stall_timeout_s is None:
                raise CommandRejected(
                    f"{mode.name} refused: this MAVSDK link was opened without a setpoint stall "
                    "timeout (offboard.yaml mavsdk_stall_timeout_s), so nothing would stop "
                    "MAVSDK's re-sending if the control loop died")
            if time.monotonic() - self._last_setpoint_s > self.stall_timeout_s:
                raise CommandRejected(
                    f"{mode.name} needs a live setpoint stream first "
                    "(send setpoints before asking for it)"
                )
            try:
                await asyncio.wait_for(self._track(self._offboard.start()), timeout_s)
            except TimeoutError:
                raise LinkTimeout(
                    f"Offboard.start gave no answer within {timeout_s:.1f} s"
                ) from None
            except Exception as exc:  # OffboardError
                raise CommandRejected(f"Offboard.start failed: {exc}") from exc
            self._offboard_started = True
        else:
            if self._offboard_started:
                await self._stop_offboard(f"switching to {mode.name}")
            await super()._request_mode(mode, cmd, timeout_s)

    # --- parameters (the protocol is BackendBase's) --------------------------------------------
    # Our own protocol code rather than MAVSDK's Param plugin: its blocking C calls cannot be
    # cancelled and outlive a timeout.
    async def _send_param_request(self, name: str) -> None:
        await self._send_direct("PARAM_REQUEST_READ", {
            "target_system": self.target_system,
            "target_component": self.target_component,
            "param_id": name,
            "param_index": -1,
        })

    async def _send_param_set(self, name: str, wire_value: float, param_type: int) -> None:
        await self._send_direct("PARAM_SET", {
            "target_system": self.target_system,
            "target_component": self.target_component,
            "param_id": name,
            "param_value": wire_value,
            "param_type": param_type,
        })

    # --- setpoints ----------------------------------------------------------------------------
    async def send_attitude_target(self, q_enu_flu: Sequence[float], thrust_norm: float) -> None:
        q = check_finite(q_enu_flu, 4, "q_enu_flu (w, x, y, z)")
        thrust = check_thrust_norm(thrust_norm)
        if self._withhold_setpoint():
            return
        euler_ned_deg = [
            math.degrees(float(a)) for a in frames.quat_to_euler(frames.quat_enu_flu_to_ned_frd(q))
        ]
        await self._offboard.set_attitude(Attitude(*euler_ned_deg, thrust))
        self._last_setpoint_s = time.monotonic()
        self._tx += 1

    async def send_rates_target(self, rates_flu_rad_s: Sequence[float], thrust_norm: float) -> None:
        p, q, r = check_finite(rates_flu_rad_s, 3, "rates_flu_rad_s")
        thrust = check_thrust_norm(thrust_norm)
        if self._withhold_setpoint():
            return
        p_frd, q_frd, r_frd = (math.degrees(float(v))
                               for v in frames.rates_flu_to_frd_rad_s((p, q, r)))
        await self._offboard.set_attitude_rate(AttitudeRate(p_frd, q_frd, r_frd, thrust))
        self._last_setpoint_s = time.monotonic()
        self._tx += 1

    def position_target_refusal(self) -> str | None:
        if self.autopilot is AutopilotKind.PX4:
            return None
        # a landed Copter ignores position targets until MAV_CMD_NAV_TAKEOFF has lifted it
        # (mode_guided.cpp); MAVSDK's offboard plugin re-sends the last target at 20 Hz from
        # Offboard.start() on, and each one (set_destination_posvelaccel) ends the takeoff
        # while the copter is still on the ground, so it would never leave it
        return ("--controller autopilot is not supported through MAVSDK against ArduPilot "
                "(MAVSDK's 20 Hz re-sending of the position target cancels GUIDED's takeoff); "
                "use a pymavlink URL (tcp:HOST:PORT)")

    async def send_position_target(self, pos_enu_m: Sequence[float],
                                   vel_enu_m_s: Sequence[float],
                                   acc_enu_m_s2: Sequence[float], yaw_rad: float) -> None:
        refusal = self.position_target_refusal()
        if refusal is not None:
            raise SetpointUnsupported(refusal)
        t = position_target_ned(pos_enu_m, vel_enu_m_s, acc_enu_m_s2, yaw_rad)
        if self._withhold_setpoint():
            return
        yaw_deg = math.degrees(t.yaw_ned_rad)
        await self._offboard.set_position_velocity_acceleration_ned(
            PositionNedYaw(*t.pos_ned_m, yaw_deg), VelocityNedYaw(*t.vel_ned_m_s, yaw_deg),
            AccelerationNed(*t.acc_ned_m_s2))
        self._last_setpoint_s = time.monotonic()
        self._tx += 1


async def open_link(
    url: str,
    *,
    timeout_s: float,
    autopilot: AutopilotKind | None,
    tlog_path: str | None,
    healthy: bool,
    source_system: int = 1,
    stall_timeout_s: float | None = None,
    signing: object | None = None,
    plausibility: PlausibilityLimits | None = None,
    target_system: int | None = None,
    target_component: int | None = None,
) -> MavsdkLink:
    """Start MAVSDK's core, add the connection, wait for the first autopilot."""
    if signing is not None:
        raise SigningRequired(
            "the MAVSDK backend cannot sign MAVLink messages (MAVSDK-Python has no signing "
            "API), and flying unsigned was not asked for: use a pymavlink connection URL "
            "(e.g. udpin:0.0.0.0:14540 or tcp:HOST:5760) with --signing-key")
    if stall_timeout_s is not None and not stall_timeout_s > 0:
        raise ValueError(f"stall_timeout_s must be positive, got {stall_timeout_s!r}")
    _route_logs_once()
    mavsdk = Mavsdk(Configuration.create_manual(int(source_system), COMPANION_COMPONENT_ID, True))
    try:
        await asyncio.wait_for(
            mavsdk.add_any_connection(parse_url(url, "mavsdk").mavsdk_form()), timeout_s)
        system = await _find_autopilot(mavsdk, timeout_s, target_system, target_component)
        if system is None:
            wanted = ("" if target_system is None and target_component is None else
                      f" from system {target_system if target_system is not None else 'any'} "
                      f"component {target_component or 1}")
            raise LinkTimeout(f"no autopilot HEARTBEAT{wanted} on {url} within {timeout_s:.1f} s "
                              "(MAVSDK)")
        kind = {Autopilot.PX4: AutopilotKind.PX4, Autopilot.ARDUPILOT: AutopilotKind.ARDUPILOT}.get(
            await system.autopilot_type()
        )
        if kind is None:
            raise ValueError(f"the autopilot on {url} is neither PX4 nor ArduPilot")
        mismatch = autopilot_mismatch(autopilot, kind, url)
        if mismatch is not None:
            raise mismatch
        sysid = await system.get_system_id()
    except LinkTimeout:  # a TimeoutError too: its own message, not "could not open"
        mavsdk.destroy()
        raise
    except TimeoutError:
        mavsdk.destroy()
        raise LinkTimeout(f"could not open {url} within {timeout_s:.1f} s (MAVSDK)") from None
    except BaseException:
        mavsdk.destroy()
        raise
    tlog = TlogWriter(tlog_path).open() if tlog_path else None
    link = MavsdkLink(
        "mavsdk+" + url,
        mavsdk,
        system,
        kind,
        sysid,
        int(source_system),
        tlog,
        healthy,
        stall_timeout_s,
        plausibility,
        component_id=target_component or 1,
    )
    link.start()
    return link


async def _find_autopilot(mavsdk: Any, timeout_s: float, target_system: int | None,
                          target_component: int | None) -> Any:
    """The first autopilot MAVSDK discovers, or, with a target system (and component), the one
    with those ids: other vehicles on the same link are passed over. None after timeout_s."""
    if target_system is None and target_component is None:
        return await mavsdk.first_autopilot(timeout_s=timeout_s)
    deadline = time.monotonic() + timeout_s
    while True:
        for system in await mavsdk.get_systems():
            if not await system.has_autopilot():
                continue
            if target_system is not None and await system.get_system_id() != target_system:
                continue
            if target_component is not None and \
                    target_component not in await system.component_ids():
                continue
            return system
        if time.monotonic() >= deadline:
            return None
        await asyncio.sleep(0.1)
