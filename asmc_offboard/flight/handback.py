"""The hand-back: how a flight ended, and giving the vehicle back to its autopilot.

Every exit path of the session ends here (docs/architecture.md, rule 6). The mode comes from
``HANDBACK`` by exit reason (flight/types.py). While the mode is asked for, a hover setpoint keeps
streaming so that the autopilot's offboard-loss failsafe does not race the request; after a lost
link or stale telemetry nothing is streamed, the companion heartbeat stops and the request is
sent once, best-effort (the autopilot's own failsafe is the backstop). After LAND at the end of a
mission or on Ctrl-C it waits, bounded by ``land_timeout_s``, for the vehicle to disarm; a second
Ctrl-C (`abort_wait`) stops that wait. After a takeover (flight/ownership.py) nothing is handed
back: the operator, the pilot or the autopilot's failsafe already flies the vehicle.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from asmc_offboard.errors import AsmcError, ImplausibleTelemetry, LinkTimeout
from asmc_offboard.flight.stream import SetpointStream, hover_setpoint
from asmc_offboard.flight.types import (
    HANDBACK,
    TAKEN_OVER,
    ExitReason,
    Phase,
    SessionOptions,
    SessionResult,
)
from asmc_offboard.link.base import Link, Telemetry
from asmc_offboard.link.modes import FlightMode


def exit_reason(exc_type: type[BaseException] | None) -> ExitReason:
    """The reason a session ends for when it leaves its ``async with`` by ``exc_type`` (None:
    normally) without having set one itself."""
    if exc_type is None:
        return ExitReason.FINISHED
    if issubclass(exc_type, (KeyboardInterrupt, asyncio.CancelledError)):
        return ExitReason.INTERRUPTED
    if issubclass(exc_type, ImplausibleTelemetry):
        return ExitReason.SAFETY_BREACH  # as in flight: never fly on it
    if issubclass(exc_type, LinkTimeout):  # a sibling of ImplausibleTelemetry (errors.py)
        return ExitReason.LINK_LOST
    return ExitReason.ERROR


class HandBack:
    """Hands one vehicle back over ``link``, recording the mode, its confirmation and any
    problem in ``result`` (see the module docstring)."""

    def __init__(self, link: Link, options: SessionOptions, result: SessionResult,
                 say: Callable[[str], None] | None = None) -> None:
        """``say`` gets the phase line naming the mode, before it is asked for."""
        self.link = link
        self.options = options
        self.result = result
        self._say = say if say is not None else (lambda text: None)
        self._abort_wait = False

    def abort_wait(self) -> None:
        """Stop waiting for the landing (a second Ctrl-C; safe from a signal handler)."""
        self._abort_wait = True

    async def run(self, last_sample: Telemetry | None, armed_by_us: bool,
                  hover_thrust_norm: float, arm_requested: bool = False) -> None:
        """Hand back if this session armed the vehicle, or asked to arm it and it is armed (an
        arm whose confirmation was lost); ``last_sample`` is the newest sample the session flew
        or streamed against."""
        reason = self.result.reason or ExitReason.ERROR
        link, opt = self.link, self.options
        if reason in TAKEN_OVER or link.relinquished is not None:
            return  # the vehicle has an owner: no mode, no setpoint, no command from us
        tel = last_sample or link.latest_telemetry()
        armed = tel is not None and tel.armed
        if not armed_by_us and not (armed and arm_requested):
            # never flew, or armed by someone else (a vehicle found armed is refused before
            # anything is asked of it): nothing of ours to hand back
            return
        mode = HANDBACK[reason]
        self.result.handback_mode = mode
        lost = reason in (ExitReason.LINK_LOST, ExitReason.STALE_TELEMETRY)
        self._say(f"handing back: {mode.name}" + (" (sent once, best-effort)" if lost else ""))
        if lost:
            link.set_healthy(False)  # stop the companion heartbeat: the controller is not healthy
        stream = None
        if not lost:
            stream = SetpointStream(
                link, lambda t: hover_setpoint(t, hover_thrust_norm, opt.idle_thrust_norm),
                opt.stale_after_s, lambda: Phase.HANDING_BACK, last_sample=last_sample,
                resend_period_s=opt.stale_resend_period_s).start()
        timeout_s = opt.lost_link_mode_timeout_s if lost else opt.command_timeout_s
        try:
            await link.set_mode(mode, timeout_s=timeout_s, confirm=not lost)
            self.result.handback_ok = True
        except (AsmcError, ValueError, OSError) as exc:  # a dead socket must not mask the cause
            self.result.notes.append(f"hand-back to {mode.value} failed: {exc}")
        finally:
            if stream is not None:
                await stream.stop()
        if (self.result.handback_ok and mode is FlightMode.LAND
                and reason in (ExitReason.FINISHED, ExitReason.INTERRUPTED)):
            await self._wait_disarmed(opt.land_timeout_s)

    async def _wait_disarmed(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self._abort_wait:
            try:
                tel = await self.link.next_telemetry(timeout_s=min(1.0, timeout_s))
            except (LinkTimeout, ImplausibleTelemetry):  # landing anyway: keep looking
                tel = self.link.latest_telemetry()
            if tel is not None and not tel.armed:
                return
        self.result.notes.append(f"still armed {timeout_s:g} s after LAND")
