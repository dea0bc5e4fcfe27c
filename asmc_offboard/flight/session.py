"""The offboard session: safety wrapped around a flight as an async context manager (docs/architecture.md).

    session = OffboardSession(link, options, log)
    async with session:                 # preflight, stream setpoints, OFFBOARD/GUIDED, arm
        result = await session.fly(pilot)
    # on every exit path: hand the vehicle back (hold or land), stop streaming, flush the log

State machine (``Phase``)::

    IDLE -> PREFLIGHT -> STREAMING -> ENGAGING -> ARMING -> FLYING -> HANDING_BACK -> DONE
                 \\___________\\____________\\_________\\________/
                             any failure: HANDING_BACK -> DONE

- PREFLIGHT reads the hover thrust (PX4 ``MPC_THR_HOVER``, ArduPilot ``MOT_THST_HOVER``) and, on
  ArduPilot, ``GUID_OPTIONS``: without bit 3 (value 8) ArduPilot reads the thrust field as a climb
  rate, so the session refuses (ConfigError) unless ``set_guid_options`` lets it set the bit.
- STREAMING sends an idle setpoint (level, current yaw, idle thrust) on every telemetry sample for
  ``stream_before_s`` of *vehicle* time before asking for the mode (PX4 refuses to arm otherwise).
- ENGAGING / ARMING run the mode and arm commands while the stream goes on (a background task).
- FLYING: one setpoint per telemetry sample, computed by the ``Pilot``; the loop ends when the
  pilot says the mission is finished or has breached a limit, on Ctrl-C (``interrupt()``), when no
  fresh sample arrives for ``stale_after_s`` of wall time (stale telemetry / link lost), or on an
  exception.
- HANDING_BACK picks the mode from ``HANDBACK`` by exit reason, keeps a hover setpoint streaming
  while it asks for it (so the autopilot's offboard-loss failsafe does not race the request), and
  after LAND (a finished mission or Ctrl-C) waits, bounded by ``land_timeout_s``, for the vehicle
  to disarm; a second Ctrl-C stops that wait.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Callable
from typing import Self

from asmc_offboard.errors import (
    AsmcError,
    CommandRejected,
    ConfigError,
    ImplausibleTelemetry,
    LinkTimeout,
)
from asmc_offboard.flight.log import FlightLog
from asmc_offboard.flight.rate_need import check_streamed_rate, streamed_rate_hz
from asmc_offboard.flight.status import count_or_na, link_record, security_status, status_to_stderr
from asmc_offboard.flight.types import (
    HANDBACK,
    AttitudeTarget,
    CommandLevel,
    ExitReason,
    Phase,
    Pilot,
    PilotOutput,
    SessionInterrupted,
    SessionOptions,
    SessionResult,
)
from asmc_offboard.frames import euler_to_quat
from asmc_offboard.link.base import Link, Telemetry
from asmc_offboard.link.modes import AutopilotKind, FlightMode, offboard_mode

GUID_OPTIONS_THRUST_BIT = 8  # ArduPilot GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust
# MAV_RESULT DENIED, UNSUPPORTED, FAILED for "stop this stream": the autopilot does not send it
HARMLESS_STREAM_REFUSALS = frozenset({2, 3, 4})
HOVER_PARAM = {AutopilotKind.PX4: "MPC_THR_HOVER", AutopilotKind.ARDUPILOT: "MOT_THST_HOVER"}


class OffboardSession:
    """Arms, streams and hands back one vehicle over one ``Link``; see the module docstring."""

    def __init__(self, link: Link, options: SessionOptions, log: FlightLog | None = None,
                 status: Callable[[str], None] | None = None) -> None:
        self.link = link
        self.options = options
        self.log = log
        self.status = status if status is not None else status_to_stderr
        self.result = SessionResult()
        self.phase = Phase.IDLE
        self.hover_thrust_norm = math.nan
        self.autopilot_params: dict[str, float] = {}
        self._stop_reason: ExitReason | None = None
        self._last_sample: Telemetry | None = None
        self._last_output: PilotOutput | None = None
        self._last_status_s = 0.0
        self._armed_by_us = False
        self._abort_wait = False

    # ------------------------------------------------------------------ state

    @property
    def armed_by_us(self) -> bool:
        """True once this session armed the vehicle: from then on a failure is a flight's
        outcome (``result.reason``), no longer a refusal to fly."""
        return self._armed_by_us

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self.result.phases.append(phase)

    def interrupt(self, reason: ExitReason = ExitReason.INTERRUPTED) -> None:
        """Ask the flight loop to end at the next sample (safe from a signal handler)."""
        if self.phase is Phase.HANDING_BACK:
            self._abort_wait = True  # a second Ctrl-C: stop waiting for the landing
        if self._stop_reason is None:
            self._stop_reason = reason

    def _check_engage(self, stream: asyncio.Task | None = None) -> None:
        """Between the steps of engaging: stop on an interrupt, surface a failed stream."""
        if self._stop_reason is not None:
            self.result.reason = self._stop_reason
            self.result.detail = self.result.detail or f"stopped during {self.phase.value}"
            raise SessionInterrupted(self.result.detail)
        if stream is not None and stream.done():
            stream.result()   # re-raises the keep-alive's failure (e.g. stale telemetry)

    # ------------------------------------------------------------------ context manager

    async def __aenter__(self) -> Self:
        try:
            await self._preflight()
            await self._engage()
        except BaseException as exc:
            await self.__aexit__(type(exc), exc, exc.__traceback__)
            raise
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: object) -> bool:
        if self.phase is Phase.DONE:
            return False
        if self.result.reason is None:
            if exc_type is None:
                self.result.reason = ExitReason.FINISHED
            elif issubclass(exc_type, (KeyboardInterrupt, asyncio.CancelledError)):
                self.result.reason = ExitReason.INTERRUPTED
            elif issubclass(exc_type, ImplausibleTelemetry):
                self.result.reason = ExitReason.SAFETY_BREACH  # as in flight: never fly on it
            elif issubclass(exc_type, LinkTimeout):
                self.result.reason = ExitReason.LINK_LOST
            else:
                self.result.reason = ExitReason.ERROR
            if exc is not None and not self.result.detail:
                self.result.detail = f"{type(exc).__name__}: {exc}"
        try:
            await self._hand_back()
        finally:
            self._enter(Phase.DONE)
            if self.log is not None:
                self.log.close(exit_reason=self.result.reason.value, exit_detail=self.result.detail,
                               handback_mode=(self.result.handback_mode.value
                                              if self.result.handback_mode else None),
                               handback_ok=self.result.handback_ok, cycles=self.result.cycles,
                               hover_thrust_norm=self.hover_thrust_norm,
                               autopilot_params=self.autopilot_params,
                               phases=[p.value for p in self.result.phases],
                               notes=self.result.notes, streams_kept=self.result.streams_kept,
                               link=link_record(self.link))
        return False

    # ------------------------------------------------------------------ phases

    async def _preflight(self) -> None:
        self._enter(Phase.PREFLIGHT)
        link, opt = self.link, self.options
        await link.request_telemetry(rate_hz=opt.telemetry_rate_hz, timeout_s=opt.command_timeout_s)
        for name in opt.streams_off:
            try:
                await link.request_message_interval(name, 0.0, timeout_s=opt.command_timeout_s)
            except CommandRejected as exc:
                if exc.result in HARMLESS_STREAM_REFUSALS:
                    # e.g. ArduPilot DENIES stopping ODOMETRY, a stream it does not send here:
                    # nothing to stop, nothing for the user to act on
                    self.result.streams_kept.append(name)
                else:
                    self.result.notes.append(f"could not stop {name}: {exc}")
            except (LinkTimeout, ValueError) as exc:
                self.result.notes.append(f"could not stop {name}: {exc}")
        self.hover_thrust_norm = float(await link.get_param(HOVER_PARAM[link.autopilot],
                                                            opt.command_timeout_s))
        if not 0.0 < self.hover_thrust_norm < 1.0:
            raise ConfigError(link.url, HOVER_PARAM[link.autopilot],
                              f"= {self.hover_thrust_norm:g}; the hover thrust must be in (0, 1)")
        if link.autopilot is AutopilotKind.ARDUPILOT:
            await self._check_guid_options()
        for name in opt.pilot_params:
            try:
                self.autopilot_params[name] = float(await link.get_param(name,
                                                                         opt.command_timeout_s))
            except (CommandRejected, LinkTimeout, ValueError) as exc:
                self.result.notes.append(f"could not read {name} ({exc}); using the default")

    async def _check_guid_options(self) -> None:
        opt = self.options
        value = int(await self.link.get_param("GUID_OPTIONS", opt.command_timeout_s))
        if value & GUID_OPTIONS_THRUST_BIT:
            return
        if not opt.set_guid_options:
            raise ConfigError(
                self.link.url, "GUID_OPTIONS",
                f"= {value}: bit 3 (value 8) is clear, so ArduPilot would read the thrust field as "
                f"a climb rate and the controller's thrust would be misread; set GUID_OPTIONS = "
                f"{value | GUID_OPTIONS_THRUST_BIT} on the vehicle, or pass --set-guid-options to "
                f"let asmc-offboard set it")
        await self.link.set_param("GUID_OPTIONS", value | GUID_OPTIONS_THRUST_BIT,
                                  opt.command_timeout_s)

    def _idle_setpoint(self, tel: Telemetry | None) -> AttitudeTarget:
        yaw = tel.yaw_rad if tel is not None else 0.0
        q = tuple(float(v) for v in euler_to_quat((0.0, 0.0, yaw)))
        return AttitudeTarget(CommandLevel.ATTITUDE, self.options.idle_thrust_norm, q_enu_flu=q)

    def _hover_setpoint(self, tel: Telemetry | None) -> AttitudeTarget:
        sp = self._idle_setpoint(tel)
        thrust = self.hover_thrust_norm if math.isfinite(self.hover_thrust_norm) else 0.5
        armed = tel is not None and tel.armed
        return AttitudeTarget(sp.level, thrust if armed else self.options.idle_thrust_norm, sp.q_enu_flu)

    async def _send(self, sp: AttitudeTarget) -> None:
        if sp.level is CommandLevel.RATES and sp.rates_flu_rad_s is not None:
            await self.link.send_rates_target(sp.rates_flu_rad_s, sp.thrust_norm)
        elif sp.level is CommandLevel.ATTITUDE and sp.q_enu_flu is not None:
            await self.link.send_attitude_target(sp.q_enu_flu, sp.thrust_norm)
        else:  # AttitudeTarget.__post_init__ makes this unreachable; a check, not an assert (-O)
            raise ValueError(f"a {sp.level.value} setpoint without its {sp.level.value}")

    async def _keepalive(self, make: Callable[[Telemetry | None], AttitudeTarget], stop: asyncio.Event,
                         started: asyncio.Event | None = None, duration_s: float = 0.0) -> None:
        """Send make(sample) on every fresh sample until `stop` is set; set `started` once
        ``duration_s`` of vehicle time has been streamed."""
        t0: float | None = None
        while not stop.is_set():
            try:
                tel = await self.link.next_telemetry(timeout_s=self.options.stale_after_s)
            except LinkTimeout as exc:
                tel = self._last_sample  # keep streaming the last known setpoint, bounded:
                engaging = self.phase in (Phase.STREAMING, Phase.ENGAGING, Phase.ARMING)
                if engaging and isinstance(exc, ImplausibleTelemetry):
                    raise  # e.g. two telemetry streams: no origin can be trusted, never arm
                if engaging and tel is not None and \
                        self.link.telemetry_age_s() > 2.0 * self.options.stale_after_s:
                    raise LinkTimeout(f"telemetry went stale ({self.link.telemetry_age_s():.2f} s)"
                                      f" during {self.phase.value}: not engaging")
                await asyncio.sleep(0.02)
                if tel is None:
                    continue
            if stop.is_set():
                break
            self._last_sample = tel
            await self._send(make(tel))
            if t0 is None:
                t0 = tel.time_boot_s
            if started is not None and tel.time_boot_s - t0 >= duration_s:
                started.set()

    @staticmethod
    async def _stop_stream(task: asyncio.Task, stop: asyncio.Event) -> BaseException | None:
        """Stop a keep-alive task, returning its exception if it failed.

        A flag as well as cancel(): on Python 3.11 ``asyncio.wait_for`` can swallow a
        cancellation that arrives as its inner wait completes (frequent at high telemetry
        rates), so cancel() alone may leave the stream running; the flag ends it at the next
        sample. Bounded: gives up after ~2 s (the task is then left cancelled-pending).
        """
        stop.set()
        for _ in range(20):
            if task.done():
                break
            task.cancel()
            await asyncio.wait({task}, timeout=0.1)
        if task.done() and not task.cancelled():
            return task.exception()
        return None

    async def _engage(self) -> None:
        link, opt = self.link, self.options
        self._enter(Phase.STREAMING)
        self.measured_telemetry_hz = math.nan
        # (vehicle time, arrival time) of the distinct samples streamed against
        samples: list[tuple[float, float]] = []
        bad_before = link.stats().rx_bad

        def idle(tel: Telemetry | None) -> AttitudeTarget:
            if tel is not None and (not samples or tel.time_boot_s > samples[-1][0]):
                samples.append((tel.time_boot_s, tel.received_monotonic_s))  # not a re-send
            return self._idle_setpoint(tel)

        streamed, stop = asyncio.Event(), asyncio.Event()
        stream = asyncio.create_task(self._keepalive(idle, stop, streamed, opt.stream_before_s))
        try:
            # ArduPilot sends no LOCAL_POSITION_NED until its EKF has a GPS origin (docs/mavlink.md)
            wall = opt.ready_timeout_s + 3.0 * opt.stream_before_s
            give_up = time.monotonic() + wall
            waiter = asyncio.ensure_future(streamed.wait())
            try:
                while not streamed.is_set():   # in slices, so Ctrl-C or a failed stream ends it
                    self._check_engage(stream)
                    if time.monotonic() > give_up:
                        raise LinkTimeout(f"no telemetry to stream setpoints against within "
                                          f"{wall:.1f} s (is the vehicle sending "
                                          "LOCAL_POSITION_NED and attitude?)")
                    await asyncio.wait({waiter}, timeout=0.1)
            finally:
                waiter.cancel()
            self._check_engage(stream)
            # the rate the loop would really get over this link (vehicle clock, so a mock's
            # speed-up does not count): refuse before the mode change and arming if too slow
            seen = list(samples)
            self.measured_telemetry_hz = streamed_rate_hz(seen)
            corrupted = link.stats().rx_bad - bad_before if bad_before >= 0 else 0
            check_streamed_rate(seen, corrupted, link.url, opt)
            self._enter(Phase.ENGAGING)
            await link.set_mode(offboard_mode(link.autopilot), timeout_s=opt.command_timeout_s)
            self._enter(Phase.ARMING)
            await self._arm_with_retry(stream)
        finally:
            failure = await self._stop_stream(stream, stop)
        if failure is not None:
            raise failure

    async def _arm_with_retry(self, stream: asyncio.Task | None = None) -> None:
        deadline = time.monotonic() + self.options.arm_timeout_s
        while True:
            self._check_engage(stream)
            try:
                await self.link.arm(timeout_s=self.options.command_timeout_s)
                self._armed_by_us = True
                return
            except CommandRejected as exc:
                # PX4 answers TEMPORARILY_REJECTED until the stream is ~1 s old (docs/mavlink.md)
                if time.monotonic() > deadline:
                    raise CommandRejected(f"arming refused until the {self.options.arm_timeout_s:g}"
                                          f" s timeout: {exc}") from exc
                await asyncio.sleep(0.2)

    # ------------------------------------------------------------------ flight

    async def fly(self, pilot: Pilot) -> SessionResult:
        """Fly the pilot until it finishes, breaches, is interrupted or loses the link."""
        self._enter(Phase.FLYING)
        opt, link = self.options, self.link
        tel = self._last_sample or link.latest_telemetry()
        if tel is None:
            tel = await link.next_telemetry(timeout_s=opt.stale_after_s)
        configure = getattr(pilot, "configure", None)
        if configure is not None:
            configure(self.autopilot_params, link.autopilot)
        pilot.begin(tel, self.hover_thrust_norm)
        while self._stop_reason is None:
            try:
                tel = await link.next_telemetry(timeout_s=opt.stale_after_s)
            except ImplausibleTelemetry as exc:  # spoofed or jumping estimate: never fly on it
                self.result.reason, self.result.detail = ExitReason.SAFETY_BREACH, str(exc)
                break
            except LinkTimeout:
                self._stale()
                break
            self._last_sample = tel
            out = pilot.step(tel, link.telemetry_age_s())
            self._last_output = out
            self.result.cycles += 1
            if out.breach is not None:
                self.result.reason, self.result.detail = ExitReason.SAFETY_BREACH, out.breach
                break
            await self._send(out.setpoint)
            self._maybe_status(tel, out)
            if out.finished:
                self.result.reason = ExitReason.FINISHED
                break
        if self.result.reason is None:
            self.result.reason = self._stop_reason or ExitReason.INTERRUPTED
        return self.result

    def _stale(self) -> None:
        age = self.link.telemetry_age_s()
        hb = self.link.heartbeat_age_s()
        self.result.detect_latency_s = age
        if hb > self.options.stale_after_s:
            self.result.reason = ExitReason.LINK_LOST
            self.result.detail = f"no message from the vehicle for {hb:.2f} s (heartbeat too)"
        else:
            self.result.reason = ExitReason.STALE_TELEMETRY
            self.result.detail = f"no fresh position/attitude for {age:.2f} s (heartbeat alive)"

    def _maybe_status(self, tel: Telemetry, out: PilotOutput) -> None:
        now = time.monotonic()
        if self.options.status_period_s <= 0 or now - self._last_status_s < self.options.status_period_s:
            return
        self._last_status_s = now
        st = self.link.stats()
        self.status(
            f"t={tel.time_boot_s:7.2f}s mode={tel.mode.value:<9} armed={'yes' if tel.armed else 'no '}"
            f" err={out.pos_err_m:6.3f}m thrust={out.setpoint.thrust_norm:5.3f}"
            f" link: {st.rx_rate_hz:5.0f} msg/s age={st.telemetry_age_s * 1000:4.0f}ms"
            f" lost={count_or_na(st.rx_lost)}" + security_status(st))

    # ------------------------------------------------------------------ hand back

    async def _hand_back(self) -> None:
        self._enter(Phase.HANDING_BACK)
        reason = self.result.reason or ExitReason.ERROR
        link, opt = self.link, self.options
        tel = self._last_sample or link.latest_telemetry()
        armed = tel is not None and tel.armed
        if not armed and not self._armed_by_us:
            return  # never flew: nothing to hand back
        mode = HANDBACK[reason]
        self.result.handback_mode = mode
        lost = reason in (ExitReason.LINK_LOST, ExitReason.STALE_TELEMETRY)
        if lost:
            link.set_healthy(False)  # stop the companion heartbeat: the controller is not healthy
        stream, stop = None, asyncio.Event()
        if not lost:
            stream = asyncio.create_task(self._keepalive(self._hover_setpoint, stop))
        try:
            await link.set_mode(mode, timeout_s=0.5 if lost else opt.command_timeout_s,
                                confirm=not lost)
            self.result.handback_ok = True
        except (AsmcError, ValueError, OSError) as exc:  # a dead socket must not mask the cause
            self.result.notes.append(f"hand-back to {mode.value} failed: {exc}")
        finally:
            if stream is not None:
                await self._stop_stream(stream, stop)
        if (self.result.handback_ok and mode is FlightMode.LAND
                and reason in (ExitReason.FINISHED, ExitReason.INTERRUPTED)):
            await self._wait_disarmed(opt.land_timeout_s)

    async def _wait_disarmed(self, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not self._abort_wait:
            try:
                tel = await self.link.next_telemetry(timeout_s=min(1.0, timeout_s))
            except LinkTimeout:
                tel = self.link.latest_telemetry()
            if tel is not None and not tel.armed:
                return
        self.result.notes.append(f"still armed {timeout_s:g} s after LAND")


