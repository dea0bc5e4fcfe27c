"""`BackendBase`: what both link backends do the same way, so each backend holds only what is
its own (its transport, its receive path and how it puts one message on the wire).

Shared: telemetry access on the backend's `TelemetryAssembler` (`self._tel`), the link counters
and `stats()`, `request_message_interval`, commands confirmed by the ack and then the HEARTBEAT
(arm, disarm, mode changes: a COMMAND_ACK says the autopilot accepted a request, not that it
happened), and the parameter protocol: PARAM_REQUEST_READ / PARAM_SET re-sent every
PARAM_RESEND_S until the PARAM_VALUE naming the parameter arrives, and `set_param`'s echo check.

A backend calls `_init_shared` in its constructor, implements `command_long`,
`_send_param_request` and `_send_param_set`, hands each PARAM_VALUE to `_on_param_bytes`, and
names the counters only it can observe in `_backend_counters`.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections import deque
from collections.abc import Awaitable, Callable, Sequence
from typing import Any

from asmc_offboard.errors import CommandRejected, ControlRelinquished, LinkTimeout
from asmc_offboard.link.base import (
    DEFAULT_COMMAND_TIMEOUT_S,
    CommandAck,
    Link,
    LinkStats,
    StatusText,
    Telemetry,
    VehicleStateListener,
    check_finite,
)
from asmc_offboard.link.modes import FlightMode, ModeCommand, encode_mode
from asmc_offboard.link.params import decode_param_value, encode_param_value
from asmc_offboard.link.plausibility import PlausibilityLimits
from asmc_offboard.link.telemetry import TelemetryAssembler
from asmc_offboard.link.wire import (
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_RESULT_ACCEPTED,
    PARAM_RESEND_S,
    message_id,
)

FORCE_DISARM_MAGIC = 21196.0   # param2 of COMPONENT_ARM_DISARM that overrides the checks
RATE_WINDOW_S = 1.0            # LinkStats.rx_rate_hz counts the messages of the last second


class BackendBase(Link):
    """The part of a `Link` both backends share (see the module docstring)."""

    def _init_shared(self, plausibility: PlausibilityLimits | None) -> None:
        self._tel = TelemetryAssembler(plausibility)
        self._rx = 0
        self._tx = 0
        self._rx_times: deque[float] = deque(maxlen=4096)
        self._t0 = time.monotonic()
        self._param_waiters: dict[str, asyncio.Future[tuple[bytes, int]]] = {}
        self._param_types: dict[str, int] = {}
        self._relinquished: str | None = None
        self._setpoints_withheld = 0

    # --- telemetry ----------------------------------------------------------------------------
    def latest_telemetry(self) -> Telemetry | None:
        return self._tel.latest()

    async def next_telemetry(self, timeout_s: float) -> Telemetry:
        return await self._tel.next(timeout_s)

    def is_armed(self) -> bool:
        return self._tel.armed

    def current_mode(self) -> FlightMode:
        return self._tel.mode

    def current_custom_mode(self) -> int:
        return self._tel.custom_mode

    def telemetry_age_s(self) -> float:
        return self._tel.age_s()

    def heartbeat_age_s(self) -> float:
        return self._tel.heartbeat_age_s()

    # --- who flies the vehicle ----------------------------------------------------------------
    def on_vehicle_state(self, listener: VehicleStateListener | None) -> None:
        self._tel.state_listener = listener

    def statustexts(self, since_monotonic_s: float = -math.inf) -> list[StatusText]:
        return self._tel.statustexts(since_monotonic_s)

    def relinquish(self, reason: str) -> None:
        if self._relinquished is None:
            self._relinquished = str(reason) or "relinquished"
            self._on_relinquish()

    def _on_relinquish(self) -> None:
        """What a backend must stop of its own when it yields the vehicle (MAVSDK: its
        setpoint re-sending); nothing for a backend that sends only what it is asked to."""

    @property
    def relinquished(self) -> str | None:
        return self._relinquished

    def _guard_command(self, what: str) -> None:
        """ControlRelinquished once the vehicle has been yielded: no command leaves any more."""
        if self._relinquished is not None:
            raise ControlRelinquished(f"{what} not sent: the vehicle was yielded "
                                      f"({self._relinquished})")

    def _withhold_setpoint(self) -> bool:
        """True (and counted) when a setpoint must not leave: the vehicle was yielded."""
        if self._relinquished is None:
            return False
        self._setpoints_withheld += 1
        return True

    def _count_rx(self, rx_s: float) -> None:
        self._rx += 1
        self._rx_times.append(rx_s)

    def _backend_counters(self) -> dict[str, Any]:
        """The LinkStats fields only this backend can observe (rx_bad, rx_lost, rx_rejected,
        rx_spoofed, signed, pinned_address); -1 for a counter it cannot see."""
        raise NotImplementedError

    def stats(self) -> LinkStats:
        now = time.monotonic()
        while self._rx_times and self._rx_times[0] < now - RATE_WINDOW_S:
            self._rx_times.popleft()
        window = min(RATE_WINDOW_S, max(now - self._t0, 1e-3))
        return LinkStats(
            rx_messages=self._rx,
            tx_messages=self._tx,
            rx_rate_hz=len(self._rx_times) / window,
            heartbeat_age_s=self._tel.heartbeat_age_s(),
            telemetry_age_s=self._tel.age_s(),
            telemetry_samples=self._tel.samples,
            rx_implausible=self._tel.implausible,
            rx_implausible_armed=self._tel.implausible_armed,
            last_implausible=self._tel.last_implausible,
            estimator_resets=self._tel.estimator_resets,
            rx_reset_explained=self._tel.reset_explained,
            vehicle_reboots=self._tel.reboots,
            last_reboot=self._tel.last_reboot,
            setpoints_withheld=self._setpoints_withheld,
            **self._backend_counters(),
        )

    async def request_message_interval(
        self, message: str | int, rate_hz: float, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> None:
        msg_id = message_id(message)
        rate = float(rate_hz)
        if not math.isfinite(rate):
            raise ValueError(f"rate_hz must be finite, got {rate_hz!r}")
        interval_us = -1.0 if rate <= 0 else 1e6 / rate
        await self.command_long(MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us), timeout_s)

    # --- commands ---------------------------------------------------------------------------
    @staticmethod
    def _command_params(params: Sequence[float]) -> list[float]:
        """COMMAND_LONG's 7 params: the given ones (finite, at most 7), then zeros."""
        values = list(check_finite(params, len(params), "command params")) if params else []
        if len(values) > 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(values)}")
        return values + [0.0] * (7 - len(values))

    @staticmethod
    def _accepted(ack: CommandAck) -> CommandAck:
        """The ack if it is ACCEPTED; CommandRejected naming the command and its MAV_RESULT."""
        if ack.result != MAV_RESULT_ACCEPTED:
            raise CommandRejected(
                f"command {ack.command} rejected: {ack.result_name} ({ack.result})",
                ack.command, ack.result, ack.result_name)
        return ack

    # --- commands confirmed by the HEARTBEAT --------------------------------------------------
    async def arm(self, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S) -> None:
        await self._arm_disarm(True, 0.0, timeout_s)

    async def disarm(self, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
                     force: bool = False) -> None:
        await self._arm_disarm(False, FORCE_DISARM_MAGIC if force else 0.0, timeout_s)

    async def _arm_disarm(self, arm: bool, param2: float, timeout_s: float) -> None:
        self._guard_command("arm" if arm else "disarm")
        deadline = time.monotonic() + float(timeout_s)
        await self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0, param2),
                                timeout_s)
        if not await self._tel.wait_heartbeat_where(lambda t: t.armed is arm,
                                                    deadline - time.monotonic()):
            raise LinkTimeout(f"{'arm' if arm else 'disarm'} acknowledged but HEARTBEAT does not "
                              f"show it after {timeout_s:.1f} s")

    async def set_mode(
        self, mode: FlightMode, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S, confirm: bool = True
    ) -> None:
        cmd = encode_mode(self.autopilot, mode)  # ValueError before any I/O
        self._guard_command(f"mode change to {mode.name}")
        deadline = time.monotonic() + float(timeout_s)
        await self._request_mode(mode, cmd, timeout_s)
        if confirm:
            await self._confirm_mode(mode, deadline, timeout_s)

    async def _request_mode(self, mode: FlightMode, cmd: ModeCommand, timeout_s: float) -> None:
        """Ask for the mode: DO_SET_MODE in this autopilot's encoding (a backend may override)."""
        await self.command_long(
            MAV_CMD_DO_SET_MODE,
            (cmd.param1_base_mode, cmd.param2_custom_mode, cmd.param3_custom_sub_mode),
            timeout_s,
        )

    async def _confirm_mode(self, mode: FlightMode, deadline: float, timeout_s: float) -> None:
        if not await self._tel.wait_heartbeat_where(lambda t: t.mode is mode,
                                                    deadline - time.monotonic()):
            raise LinkTimeout(f"{mode.name} was acknowledged but HEARTBEAT still reports "
                              f"{self._tel.mode.name} after {timeout_s:.1f} s")

    # --- parameters ---------------------------------------------------------------------------
    async def _send_param_request(self, name: str) -> None:
        """Put one PARAM_REQUEST_READ for `name` on the wire (counted in _tx)."""
        raise NotImplementedError

    async def _send_param_set(self, name: str, wire_value: float, param_type: int) -> None:
        """Put one PARAM_SET on the wire (counted in _tx)."""
        raise NotImplementedError

    def _on_param_bytes(self, name: str, raw: bytes, param_type: int) -> None:
        """A PARAM_VALUE arrived: its value's 4 bytes as received and its MAV_PARAM_TYPE."""
        self._param_types[name] = int(param_type)
        fut = self._param_waiters.get(name)
        if fut is not None and not fut.done():
            fut.set_result((raw, int(param_type)))

    async def _fetch_param(self, name: str, timeout_s: float,
                           send: Callable[[], Awaitable[None]]) -> tuple[bytes, int]:
        """`send()` (re-sent every PARAM_RESEND_S) until the PARAM_VALUE naming `name` arrives."""
        if not name or len(name) > 16:
            raise ValueError(f"parameter name must be 1-16 characters, got {name!r}")
        deadline = time.monotonic() + float(timeout_s)
        loop = asyncio.get_running_loop()
        try:
            while True:
                fut: asyncio.Future[tuple[bytes, int]] = loop.create_future()
                self._param_waiters[name] = fut
                await send()
                until = min(time.monotonic() + PARAM_RESEND_S, deadline)
                try:
                    return await asyncio.wait_for(fut, max(0.0, until - time.monotonic()))
                except TimeoutError:
                    if time.monotonic() >= deadline:
                        raise LinkTimeout(
                            f"no PARAM_VALUE for {name} within {timeout_s:.2f} s "
                            "(does the vehicle have this parameter?)"
                        ) from None
        finally:
            self._param_waiters.pop(name, None)

    async def get_param(
        self, name: str, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> int | float:
        raw, ptype = await self._fetch_param(name, timeout_s,
                                             lambda: self._send_param_request(name))
        return decode_param_value(raw, ptype, self.autopilot)

    async def set_param(
        self, name: str, value: float, timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S
    ) -> int | float:
        self._guard_command(f"parameter write {name}")
        deadline = time.monotonic() + float(timeout_s)
        if name not in self._param_types:
            await self.get_param(name, timeout_s)
        ptype = self._param_types[name]
        wire = encode_param_value(value, ptype, self.autopilot)
        raw, ptype = await self._fetch_param(name, max(0.0, deadline - time.monotonic()),
                                             lambda: self._send_param_set(name, wire, ptype))
        echoed = decode_param_value(raw, ptype, self.autopilot)
        wanted = decode_param_value(wire, ptype, self.autopilot)
        if echoed != wanted:
            raise CommandRejected(f"parameter {name}: asked for {value!r}, vehicle kept {echoed!r}")
        return echoed


def address_text(addr: object) -> str | None:
    """A pinned address for `LinkStats.pinned_address`: a (host, port) tuple (UDP) as
    "host:port", a host (tcpin) as it is; None when nothing is pinned."""
    if isinstance(addr, tuple):
        return f"{addr[0]}:{addr[1]}"
    return str(addr) if addr else None
