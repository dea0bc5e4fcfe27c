"""The hand-back: how a flight ended, and giving the vehicle back to its autopilot.

Every exit path of the session ends here (docs/architecture.md, rule 6). The mode comes from
``HANDBACK`` by exit reason (flight/types.py). While the mode is asked for, a hover setpoint keeps
streaming so that the autopilot's offboard-loss failsafe does not race the request; after a lost
link or stale telemetry nothing is streamed, the companion heartbeat stops and the request is
sent once, best-effort (the autopilot's own failsafe is the backstop). After LAND at the end of a
mission or on Ctrl-C it waits, bounded by ``land_timeout_s``, for the vehicle to disarm; a second
Ctrl-C (`abort_wait`) stops that wait. After a takeover (flight/ownership.py) nothing is handed
back: the operator, the pilot or the autopilot's failsafe already flies the vehicle.

A lost link whose request found no ack may be an autopilot that moved (a MAVLink router that
restarted and now sends from another port). If the link re-learns its address within
`REPIN_WAIT_S` (link/repin.py: the old address silent, the autopilot's heartbeats from one new
address only) and the autopilot there is still armed in the offboard mode, the mode is asked for
again there and confirmed. Found disarmed (it rebooted: a new boot is disarmed) or in another mode
(its own failsafe or an operator has it), nothing more is sent: that is a takeover.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from asmc_offboard.errors import AsmcError, ImplausibleTelemetry, LinkTimeout
from asmc_offboard.flight.stream import PositionHold, SetpointStream, hover_setpoint
from asmc_offboard.flight.types import (
    HANDBACK,
    TAKEN_OVER,
    ExitReason,
    Phase,
    SessionOptions,
    SessionResult,
)
from asmc_offboard.link.base import Link, Telemetry
from asmc_offboard.link.modes import FlightMode, mode_label, offboard_mode

# after a lost link: how long the hand-back waits for the link to re-learn a moved autopilot's
# address (link/repin.py: 1.5 s of silence, then two of its heartbeats 0.8 s apart; a 1 Hz
# autopilot back 0.3 s after going silent was re-pinned 2.3 s after it, one back within 1 s is
# by ~3 s). The link stops the wait once the silence reaches 1.5 s with nobody else sending: a
# dead link ends at most 0.5 s later than it did without re-pinning.
REPIN_WAIT_S = 5.0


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
            # position targets (the autopilot's controller): hold where the hand-back began
            make = (PositionHold() if opt.position_targets else
                    lambda t: hover_setpoint(t, hover_thrust_norm, opt.idle_thrust_norm))
            stream = SetpointStream(
                link, make,
                opt.stale_after_s, lambda: Phase.HANDING_BACK, last_sample=last_sample,
                resend_period_s=opt.stale_resend_period_s).start()
        timeout_s = opt.lost_link_mode_timeout_s if lost else opt.command_timeout_s
        started_s = time.monotonic()
        try:
            await link.set_mode(mode, timeout_s=timeout_s, confirm=not lost)
            self.result.handback_ok = True
        except (AsmcError, ValueError, OSError) as exc:  # a dead socket must not mask the cause
            self.result.notes.append(f"hand-back to {mode.value} failed: {exc}")
        finally:
            if stream is not None:
                await stream.stop()
        if lost and not self.result.handback_ok:
            await self._after_repin(mode, started_s)
        if (self.result.handback_ok and mode is FlightMode.LAND
                and reason in (ExitReason.FINISHED, ExitReason.INTERRUPTED)):
            await self._wait_disarmed(opt.land_timeout_s)

    async def _after_repin(self, mode: FlightMode, since_s: float) -> None:
        """The lost link's request was not acknowledged: if the autopilot turns up at another
        address (the link re-pins, link/repin.py), ask for ``mode`` there, unless it has another
        owner by now (see the module docstring)."""
        link = self.link
        if not await link.wait_repinned(REPIN_WAIT_S, since_s):
            return
        where = link.stats().pinned_address
        if not link.is_armed():
            self._note(f"the autopilot came back at {where} disarmed (it rebooted?): "
                       "nothing more handed back")
            return
        current = link.current_mode()
        if current is not offboard_mode(link.autopilot):
            self._note(f"the autopilot came back at {where} in "
                       f"{mode_label(link.autopilot, link.current_custom_mode())}: its failsafe "
                       "or an operator has it, nothing more handed back")
            return
        self._say(f"the autopilot came back at {where} (link re-pinned): handing back "
                  f"{mode.name} there")
        try:
            await link.set_mode(mode, timeout_s=self.options.command_timeout_s)
        except (AsmcError, ValueError, OSError) as exc:
            self._note(f"hand-back to {mode.value} at {where} failed: {exc}")
            return
        self.result.handback_ok = True
        self._note(f"the autopilot came back at {where} (link re-pinned): {mode.value} "
                   "confirmed there")

    def _note(self, text: str) -> None:
        self.result.notes.append(text)
        self._say(text)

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
