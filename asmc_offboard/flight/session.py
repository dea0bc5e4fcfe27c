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
  to disarm; a second Ctrl-C stops that wait (flight/handback.py).

The setpoint streams before and after the flight are `SetpointStream`s (flight/stream.py).
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from collections.abc import Callable
from typing import Self

from asmc_offboard.errors import (
    CommandRejected,
    ConfigError,
    ImplausibleTelemetry,
    LinkTimeout,
    SessionInterrupted,
    VehicleAlreadyArmed,
    VehicleTakenOver,
)
from asmc_offboard.flight.actions import ActionRunner
from asmc_offboard.flight.handback import HandBack, exit_reason
from asmc_offboard.flight.log import FlightLog
from asmc_offboard.flight.ownership import OwnershipWatch, TakeoverKind
from asmc_offboard.flight.rate_need import check_streamed_rate, streamed_rate_hz
from asmc_offboard.flight.status import Console, FlightStatus, format_status, link_record
from asmc_offboard.flight.stream import (
    PositionHold,
    SetpointStream,
    hover_setpoint,
    idle_setpoint,
    send_setpoint,
)
from asmc_offboard.flight.types import (
    AttitudeTarget,
    ExitReason,
    Phase,
    Pilot,
    PilotOutput,
    PositionTarget,
    SessionOptions,
    SessionResult,
)
from asmc_offboard.link.base import Link, LinkStats, Telemetry, VehicleState, gate_note
from asmc_offboard.link.modes import (
    AutopilotKind,
    FlightMode,
    LandedState,
    mode_label,
    offboard_mode,
)
from asmc_offboard.link.wire import MAV_CMD_NAV_TAKEOFF

GUID_OPTIONS_THRUST_BIT = 8  # ArduPilot GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET thrust is thrust
# MAV_RESULT DENIED, UNSUPPORTED, FAILED for "stop this stream": the autopilot does not send it
HARMLESS_STREAM_REFUSALS = frozenset({2, 3, 4})
HOVER_PARAM = {AutopilotKind.PX4: "MPC_THR_HOVER", AutopilotKind.ARDUPILOT: "MOT_THST_HOVER"}
# the autopilot's STATUSTEXTs this long before a takeover (and up to the log's close after it)
# are its cause where the autopilot names one (a failsafe); an operator's switch says nothing
TAKEOVER_TEXT_WINDOW_S = 10.0
TAKEOVER_TEXTS_KEPT = 6
MAV_SEVERITY_WARNING = 4  # failsafes announce themselves at WARNING or worse, not at INFO
# ArduPilot GUIDED takeoff before position targets (fly --controller autopilot): the targets
# start once the copter is this high above where it armed (or says it is no longer landed)...
LIFT_HANDOVER_M = 0.25
LIFT_TIMEOUT_S = 15.0  # ...or the flight ends (wall time; LAND) if it has not lifted by then
# At stale_after_s (0.5 s) a 1 Hz HEARTBEAT cannot tell a dead link from a live one that stopped
# its telemetry: the last one may be 0.0-1.0 s old either way (a mock killed 15 ms after its
# heartbeat read as "heartbeat alive" in CI). The mode is sent on the first guess; the reason is
# settled after the hand-back: a heartbeat newer than the detection means the link lives, none for
# HEARTBEAT_LOST_S (one period + half) means it is lost.
HEARTBEAT_LOST_S = 1.5


class OffboardSession:
    """Arms, streams and hands back one vehicle over one ``Link``; see the module docstring."""

    def __init__(self, link: Link, options: SessionOptions, log: FlightLog | None = None,
                 status: Callable[[str], None] | None = None,
                 console: Console | None = None, actions: ActionRunner | None = None) -> None:
        """``console`` shows the phase lines and the live status line (default: stderr);
        ``status`` takes the lines that must never be dropped (a takeover; default: the
        console's ``line``); ``actions``, the mission's timed actions (flight/actions.py), are
        ticked every cycle, stopped before the hand-back and undone after it."""
        self.link = link
        self.options = options
        self.log = log
        self.console = console if console is not None else Console()
        self.status = status if status is not None else self.console.line
        self.result = SessionResult()
        self.phase = Phase.IDLE
        self.hover_thrust_norm = math.nan
        # distinct samples per second of vehicle time while streaming before arming (NaN until
        # measured; the log's telemetry_measured_hz)
        self.measured_telemetry_hz = math.nan
        self.autopilot_params: dict[str, float] = {}  # what the pilot reads (pilot_params)
        # for meta.json: every parameter read (as found) and every one set (found -> set to)
        self.params_read: dict[str, float] = {}
        self.params_set: dict[str, dict[str, float]] = {}
        self._stop_reason: ExitReason | None = None
        self._last_sample: Telemetry | None = None
        self._last_output: PilotOutput | None = None
        self._last_status_s = 0.0
        self._repins_said = 0  # re-pins of the link already said (link/repin.py)
        self._repins_engaging: int | None = None  # the link's re-pins when streaming began
        self._reboots_preflight: int | None = None  # the vehicle's reboots when preflight began
        self._armed_by_us = False
        self._lift_origin_z_m = 0.0
        self._lift_deadline_s = math.inf
        self._stale_at_s: float | None = None  # when _stale() fired (time.monotonic)
        self._found_armed = False
        self._arm_requested = False
        self._t0_monotonic_s = time.monotonic()
        self._watch = OwnershipWatch(link.autopilot)
        self._handback = HandBack(link, options, self.result, say=self.console.say)
        self.actions = actions

    # ------------------------------------------------------------------ state

    @property
    def armed_by_us(self) -> bool:
        """True once this session armed the vehicle (or took over an armed one, with
        ``take_over_armed``): from then on a failure is a flight's outcome (``result.reason``),
        no longer a refusal to fly."""
        return self._armed_by_us

    @property
    def taken_over(self) -> bool:
        """True once a heartbeat showed that someone else flies the vehicle (ownership.py)."""
        return self.result.takeover is not None

    def _on_vehicle_state(self, state: VehicleState) -> None:
        """Every autopilot HEARTBEAT, as it is handled: a mode or armed state the session did not
        ask for ends the flight here, before any later message, and the link sends nothing more."""
        takeover = self._watch.check(state, self._cause_texts(state.received_monotonic_s))
        if takeover is None:
            return
        self.link.relinquish(takeover.describe())  # first: no setpoint or command from here on
        reason = (ExitReason.VEHICLE_DISARMED if takeover.kind is TakeoverKind.DISARMED
                  else ExitReason.OPERATOR_TAKEOVER)
        self.result.takeover = takeover
        self.result.reason, self.result.detail = reason, takeover.describe()
        self._stop_reason = reason
        self.status(f"TAKEN OVER: {takeover.describe()}")

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self.result.phases.append(phase)

    def interrupt(self, reason: ExitReason = ExitReason.INTERRUPTED) -> None:
        """Ask the flight loop to end at the next sample (safe from a signal handler)."""
        if self.phase is Phase.HANDING_BACK:
            self._handback.abort_wait()  # a second Ctrl-C: stop waiting for the landing
        if self._stop_reason is None:
            self._stop_reason = reason

    def _check_engage(self, stream: SetpointStream | None = None) -> None:
        """Between the steps of engaging: stop on an interrupt, surface a failed stream."""
        if self._stop_reason is not None:
            self.result.reason = self._stop_reason
            self.result.detail = self.result.detail or f"stopped during {self.phase.value}"
            if self.taken_over:
                raise VehicleTakenOver(self.result.detail)
            raise SessionInterrupted(self.result.detail)
        if stream is not None:
            stream.check()   # re-raises the stream's failure (e.g. stale telemetry)
        if self._reboots_preflight is not None:
            stats = self.link.stats()
            if stats.vehicle_reboots != self._reboots_preflight:
                # what preflight asked of it (streams, parameters, GUID_OPTIONS) went to the
                # vehicle before its reboot; nothing was armed
                raise LinkTimeout(f"the autopilot rebooted during {self.phase.value} "
                                  f"({stats.last_reboot}): not engaging; what was set before "
                                  "the reboot is gone, fly again once it is up")
        if self._repins_engaging is not None:
            stats = self.link.stats()
            if stats.repins != self._repins_engaging:
                # the autopilot's address was re-learned (link/repin.py): whatever the samples
                # streamed against and the origin would be, they are not from one sender
                moved = stats.repin_history[-1] if stats.repin_history else "?"
                raise LinkTimeout(f"the link lost the autopilot and re-learned its address "
                                  f"({moved}) during {self.phase.value}: not engaging on it")

    # ------------------------------------------------------------------ context manager

    async def __aenter__(self) -> Self:
        self.link.on_vehicle_state(self._on_vehicle_state)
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
        self._watch.stop()  # from here the session asks for modes itself
        if self.taken_over:
            self._name_the_cause()
        if self.result.reason is None:
            self.result.reason = exit_reason(exc_type)
            if exc is not None and not self.result.detail:
                self.result.detail = f"{type(exc).__name__}: {exc}"
        try:
            self._enter(Phase.HANDING_BACK)
            self.console.end()
            if self.actions is not None:
                await self.actions.stop()   # nothing more of the mission's is sent
            await self._handback.run(self._last_sample, self._armed_by_us, self.hover_thrust_norm,
                                     arm_requested=self._arm_requested)
        finally:
            self._enter(Phase.DONE)
            await self._settle_link_reason()
            self._say_handed_back()
            self._say_repins(final=True)
            await self._finish_actions()
            self.link.on_vehicle_state(None)
            if self.log is not None:
                self.log.close(exit_reason=self.result.reason.value, exit_detail=self.result.detail,
                               handback_mode=(self.result.handback_mode.value
                                              if self.result.handback_mode else None),
                               handback_ok=self.result.handback_ok, cycles=self.result.cycles,
                               hover_thrust_norm=self.hover_thrust_norm,
                               autopilot_params=self.params_read,
                               autopilot_params_set=self.params_set,
                               phases=[p.value for p in self.result.phases],
                               notes=self.result.notes, streams_kept=self.result.streams_kept,
                               link=link_record(self.link),
                               takeover=self._takeover_record(),
                               **(self.actions.record() if self.actions is not None else {}))
        return False

    async def _finish_actions(self) -> None:
        """After the hand-back: the actions' parameters set back (restore_params) while the
        link still carries commands, and their summary line."""
        if self.actions is None:
            return
        # lost as the exit settled it, or no heartbeat for HEARTBEAT_LOST_S: a 1 Hz heartbeat
        # 0.5-1.0 s old is a live link (judged at stale_after_s, real ArduPilot's wind was left
        # at 10 m/s after 8 of the campaign's 20 wind-10 flights)
        hb = self.link.heartbeat_age_s()
        lost = self.result.reason is ExitReason.LINK_LOST or hb > HEARTBEAT_LOST_S
        why_not = ("taken over: this link sends nothing more" if self.taken_over
                   else f"link lost (no heartbeat for {hb:.1f} s)" if lost else "")
        try:
            await self.actions.restore(not why_not, why_not)
        except Exception as exc:  # noqa: BLE001 - the log must still close: say what failed
            self.result.notes.append(f"restoring parameters failed: {type(exc).__name__}: {exc}")
        self.console.say(self.actions.summary())

    def _say_handed_back(self) -> None:
        """The hand-back's outcome as a phase line, from what `HandBack` recorded."""
        res = self.result
        if res.takeover is not None:
            self.console.say("nothing handed back: taken over (no command sent after it)")
        elif res.handback_mode is None:
            self.console.say("nothing to hand back (never armed)")
        elif res.reason in (ExitReason.LINK_LOST, ExitReason.STALE_TELEMETRY):
            return  # sent once, unconfirmed: said when it was sent
        elif not res.handback_ok:
            self.console.say(f"{res.handback_mode.name} not confirmed (see the notes)")
        elif (res.handback_mode is FlightMode.LAND
              and res.reason in (ExitReason.FINISHED, ExitReason.INTERRUPTED)
              and not any(n.startswith("still armed") for n in res.notes)):
            self.console.say("landed: LAND confirmed, disarmed")
        else:
            self.console.say(f"{res.handback_mode.name} confirmed")

    def _cause_texts(self, heartbeat_monotonic_s: float) -> tuple:
        """The autopilot's warnings (and worse) from TAKEOVER_TEXT_WINDOW_S before a takeover's
        heartbeat until now: its failsafe's name, where it gives one."""
        since = heartbeat_monotonic_s - TAKEOVER_TEXT_WINDOW_S
        texts = [t for t in self.link.statustexts(since) if t.severity <= MAV_SEVERITY_WARNING]
        return tuple(texts[-TAKEOVER_TEXTS_KEPT:])

    def _name_the_cause(self) -> None:
        """The takeover with the autopilot's words around it, up to now: a failsafe may name
        itself in the same burst as its mode change, just after the HEARTBEAT (ArduPilot's
        'Battery Failsafe' arrived with it on real SITL)."""
        takeover = self.result.takeover
        texts = self._cause_texts(takeover.heartbeat_monotonic_s)
        self.result.takeover = dataclasses.replace(takeover, statustexts=texts)
        self.result.detail = self.result.takeover.describe()

    def _takeover_record(self) -> dict[str, object] | None:
        """meta.json's account of a takeover."""
        takeover = self.result.takeover
        if takeover is None:
            return None
        record = takeover.record(self._t0_monotonic_s)
        record["vehicle_time_boot_s"] = (self._last_sample.time_boot_s
                                         if self._last_sample is not None else None)
        return record

    # ------------------------------------------------------------------ phases

    async def _preflight(self) -> None:
        self._enter(Phase.PREFLIGHT)
        link, opt = self.link, self.options
        self._reboots_preflight = link.stats().vehicle_reboots
        self._found_armed = link.is_armed()
        if self._found_armed and not opt.take_over_armed:
            raise VehicleAlreadyArmed(
                f"the vehicle at {link.url} is already armed, in "
                f"{mode_label(link.autopilot, link.current_custom_mode())}: someone is flying it. "
                "Nothing was asked of it. Pass --take-over-armed to take it over where it is "
                "(the mission then starts from its position)")
        self._watch.expect(Phase.PREFLIGHT.value, None, self._found_armed)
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
        # PX4's ODOMETRY carries EKF2's reset counter; ArduPilot sends no ODOMETRY (its resets
        # stay unseen: docs/security.md)
        if opt.estimator_reset_rate_hz > 0 and link.autopilot is AutopilotKind.PX4:
            try:
                await link.request_message_interval("ODOMETRY", opt.estimator_reset_rate_hz,
                                                    timeout_s=opt.command_timeout_s)
            except (CommandRejected, LinkTimeout, ValueError) as exc:
                self.result.notes.append(f"could not ask for ODOMETRY (estimator resets will "
                                         f"not be seen; a reset's jump holds the flight): {exc}")
        if opt.motor_output_rate_hz > 0:
            try:
                await link.request_message_interval("SERVO_OUTPUT_RAW", opt.motor_output_rate_hz,
                                                    timeout_s=opt.command_timeout_s)
            except (CommandRejected, LinkTimeout, ValueError) as exc:
                self.result.notes.append(f"could not ask for SERVO_OUTPUT_RAW (motor_out_mean "
                                         f"stays NaN unless the autopilot sends it): {exc}")
        self.hover_thrust_norm = float(await link.get_param(HOVER_PARAM[link.autopilot],
                                                            opt.command_timeout_s))
        self.params_read[HOVER_PARAM[link.autopilot]] = self.hover_thrust_norm
        self.console.say(f"preflight: hover thrust {self.hover_thrust_norm:.2f} "
                         f"({HOVER_PARAM[link.autopilot]})")
        if not 0.0 < self.hover_thrust_norm < 1.0:
            raise ConfigError(link.url, HOVER_PARAM[link.autopilot],
                              f"= {self.hover_thrust_norm:g}; the hover thrust must be in (0, 1)")
        if link.autopilot is AutopilotKind.ARDUPILOT and not opt.position_targets:
            # GUID_OPTIONS bit 3 matters to SET_ATTITUDE_TARGET's thrust only
            await self._check_guid_options()
        for name in opt.pilot_params:
            try:
                self.autopilot_params[name] = float(await link.get_param(name,
                                                                         opt.command_timeout_s))
                self.params_read[name] = self.autopilot_params[name]
            except (CommandRejected, LinkTimeout, ValueError) as exc:
                self.result.notes.append(f"could not read {name} ({exc}); using the default")

    async def _check_guid_options(self) -> None:
        opt = self.options
        value = int(await self.link.get_param("GUID_OPTIONS", opt.command_timeout_s))
        self.params_read["GUID_OPTIONS"] = value
        if value & GUID_OPTIONS_THRUST_BIT:
            self.console.say(f"preflight: GUID_OPTIONS {value} (bit 3 set: thrust is thrust)")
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
        self.params_set["GUID_OPTIONS"] = {"found": value,
                                           "set_to": value | GUID_OPTIONS_THRUST_BIT}
        self.console.say(f"preflight: GUID_OPTIONS {value} -> "
                         f"{value | GUID_OPTIONS_THRUST_BIT} (set bit 3: thrust is thrust)")

    async def _engage(self) -> None:
        link, opt = self.link, self.options
        self._enter(Phase.STREAMING)
        self._repins_engaging = link.stats().repins
        self.console.say("streaming setpoints")
        self.measured_telemetry_hz = math.nan
        # (vehicle time, arrival time) of the distinct samples streamed against
        samples: list[tuple[float, float]] = []
        bad_before = link.stats().rx_bad

        hold = PositionHold(follow=not self._found_armed)

        def idle(tel: Telemetry | None) -> AttitudeTarget | PositionTarget:
            if tel is not None and (not samples or tel.time_boot_s > samples[-1][0]):
                samples.append((tel.time_boot_s, tel.received_monotonic_s))  # not a re-send
            if opt.position_targets:
                # the autopilot's own controller: a position target under the vehicle (PX4
                # arms in OFFBOARD only on a live stream; an attitude one would be the wrong
                # kind of offboard control), or where a vehicle taken over armed is
                return hold(tel)
            if self._found_armed:  # taking over a flying vehicle: hover, never idle thrust
                return hover_setpoint(tel, self.hover_thrust_norm, opt.idle_thrust_norm)
            return idle_setpoint(tel, opt.idle_thrust_norm)

        stream = SetpointStream(link, idle, opt.stale_after_s, lambda: self.phase,
                                last_sample=self._last_sample,
                                resend_period_s=opt.stale_resend_period_s,
                                duration_s=opt.stream_before_s).start()
        try:
            # ArduPilot sends no LOCAL_POSITION_NED until its EKF has a GPS origin (docs/mavlink.md)
            wall = opt.ready_timeout_s + 3.0 * opt.stream_before_s
            give_up = time.monotonic() + wall
            waiter = asyncio.ensure_future(stream.started.wait())
            try:
                while not stream.started.is_set():   # in slices, so Ctrl-C or a failed stream ends it
                    self._check_engage(stream)
                    if time.monotonic() > give_up:
                        raise LinkTimeout(f"no telemetry to stream setpoints against within "
                                          f"{wall:.1f} s (is the vehicle sending "
                                          "LOCAL_POSITION_NED and attitude?)"
                                          f"{gate_note(link.stats())}")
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
            offboard = offboard_mode(link.autopilot)
            name = offboard.name  # OFFBOARD (PX4) or GUIDED (ArduPilot)
            self.console.say(f"{name} requested ({self.measured_telemetry_hz:.0f} Hz telemetry)")
            await link.set_mode(offboard, timeout_s=opt.command_timeout_s)
            self.console.say(f"{name} confirmed")
            self._watch.expect(Phase.ENGAGING.value, offboard, self._found_armed)
            self._check_engage(stream)
            self._enter(Phase.ARMING)
            # arming in progress: armed is checked once the arm is confirmed
            self._watch.expect(Phase.ARMING.value, offboard, True if self._found_armed else None)
            if self._found_armed:
                self._armed_by_us = True  # taken over armed (take_over_armed): ours from here
            else:
                self.console.say("arming")
                await self._arm_with_retry(stream)
                self._watch.expect(Phase.ARMING.value, offboard, True)
            self._check_engage(stream)
        finally:
            failure = await stream.stop()
            self._last_sample = stream.last_sample
        if failure is not None:
            raise failure

    async def _arm_with_retry(self, stream: SetpointStream | None = None) -> None:
        deadline = time.monotonic() + self.options.arm_timeout_s
        while True:
            self._check_engage(stream)
            self._arm_requested = True
            try:
                await self.link.arm(timeout_s=self.options.command_timeout_s)
                self._armed_by_us = True
                return
            except CommandRejected as exc:
                # PX4 answers TEMPORARILY_REJECTED until the stream is ~1 s old (docs/mavlink.md)
                if time.monotonic() > deadline:
                    raise CommandRejected(f"arming refused until the {self.options.arm_timeout_s:g}"
                                          f" s timeout: {exc}") from exc
                await asyncio.sleep(self.options.arm_retry_period_s)

    # ------------------------------------------------------------------ flight

    async def fly(self, pilot: Pilot) -> SessionResult:
        """Fly the pilot until it finishes, breaches, is interrupted or loses the link."""
        self._enter(Phase.FLYING)
        opt, link = self.options, self.link
        self._watch.expect(Phase.FLYING.value, offboard_mode(link.autopilot), True)
        tel = self._last_sample or link.latest_telemetry()
        if tel is None:
            tel = await link.next_telemetry(timeout_s=opt.stale_after_s)
        pilot.configure(self.autopilot_params, link.autopilot)
        pilot.begin(tel, self.hover_thrust_norm)
        lift = self._guided_takeoff_needed()
        if lift:
            await self._guided_takeoff(tel)
        while self._stop_reason is None:
            try:
                tel = await link.next_telemetry(timeout_s=opt.stale_after_s)
            except ImplausibleTelemetry as exc:  # spoofed or jumping estimate: never fly on it
                self.result.reason, self.result.detail = ExitReason.SAFETY_BREACH, str(exc)
                break
            except LinkTimeout:
                if not self.taken_over:
                    self._stale()
                break
            if self._stop_reason is not None:  # e.g. a takeover while we waited
                break
            self._last_sample = tel
            out = pilot.step(tel, link.telemetry_age_s())
            self._last_output = out
            self.result.cycles += 1
            if out.breach is not None:
                self.result.reason, self.result.detail = ExitReason.SAFETY_BREACH, out.breach
                break
            if lift:
                lift = self._still_lifting(tel)
            if not lift:
                await send_setpoint(link, out.setpoint)
            if self.actions is not None:
                refused = self.actions.tick(out.mission_time_s, out.segment_index)
                if refused is not None:   # on_refused: hold
                    self.result.reason = ExitReason.ACTION_REFUSED
                    self.result.detail = refused
                    break
            self._maybe_status(tel, out)
            if out.finished:
                self.result.reason = ExitReason.FINISHED
                break
        if self.taken_over:  # whatever the last cycle said, the vehicle is someone else's
            self.result.reason = self._stop_reason
            self._name_the_cause()
        if self.result.reason is None:
            self.result.reason = self._stop_reason or ExitReason.INTERRUPTED
        return self.result

    def _guided_takeoff_needed(self) -> bool:
        """A landed ArduPilot flies no position target (mode_guided.cpp: every position
        sub-mode runs make_safe_ground_handling while land_complete); MAV_CMD_NAV_TAKEOFF lifts
        it first (docs/flying.md). PX4's OFFBOARD position control takes off by itself."""
        return (self.options.position_targets and self.link.autopilot is AutopilotKind.ARDUPILOT
                and not self._found_armed)

    async def _guided_takeoff(self, tel: Telemetry) -> None:
        """MAV_CMD_NAV_TAKEOFF (param7: height above home [m]); the loop then sends no target
        until `_still_lifting` says the copter has left the ground (each target would end the
        takeoff, and on the ground it would stay there)."""
        height = self.options.takeoff_height_m
        self.console.say(f"GUIDED takeoff to {height:.2f} m (MAV_CMD_NAV_TAKEOFF); position "
                         "targets once airborne")
        self._lift_origin_z_m = float(tel.pos_enu_m[2])
        self._lift_deadline_s = time.monotonic() + LIFT_TIMEOUT_S
        await self.link.command_long(MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, height),
                                     timeout_s=self.options.command_timeout_s)

    def _still_lifting(self, tel: Telemetry) -> bool:
        """True until the copter is off the ground (ArduPilot's landed state no longer
        ON_GROUND, i.e. land_complete cleared, or LIFT_HANDOVER_M above where it armed);
        CommandRejected (an error: hand back in LAND) if that takes more than LIFT_TIMEOUT_S."""
        height = float(tel.pos_enu_m[2]) - self._lift_origin_z_m
        if (tel.landed_state in (LandedState.IN_AIR, LandedState.TAKEOFF)
                or height >= LIFT_HANDOVER_M):
            self.console.say(f"airborne ({height:.2f} m): streaming position targets")
            return False
        if time.monotonic() > self._lift_deadline_s:
            raise CommandRejected(f"the GUIDED takeoff did not leave the ground within "
                                  f"{LIFT_TIMEOUT_S:g} s (height {height:.2f} m)")
        return True

    def _stale(self) -> None:
        age = self.link.telemetry_age_s()
        hb = self.link.heartbeat_age_s()
        self.result.detect_latency_s = age
        self._stale_at_s = time.monotonic()
        if hb > self.options.stale_after_s:
            self.result.reason = ExitReason.LINK_LOST
            self.result.detail = f"no message from the vehicle for {hb:.2f} s (heartbeat too)"
        else:
            self.result.reason = ExitReason.STALE_TELEMETRY
            self.result.detail = f"no fresh position/attitude for {age:.2f} s (heartbeat alive)"

    async def _settle_link_reason(self) -> None:
        """After a stale/lost hand-back: wait (at most until the last heartbeat is
        HEARTBEAT_LOST_S old) for a heartbeat newer than the detection, and name the reason by
        what came: STALE_TELEMETRY if one did, LINK_LOST if none. The mode already sent stays
        what the first guess chose (meta.json handback_mode)."""
        res, link = self.result, self.link
        if self._stale_at_s is None or res.reason not in (ExitReason.LINK_LOST,
                                                           ExitReason.STALE_TELEMETRY):
            return
        while True:
            hb = link.heartbeat_age_s()
            since_detection = time.monotonic() - self._stale_at_s
            if hb < since_detection:
                if res.reason is ExitReason.LINK_LOST:
                    res.reason = ExitReason.STALE_TELEMETRY
                    res.detail += f"; then a heartbeat {since_detection - hb:.2f} s after it"
                return
            if hb > HEARTBEAT_LOST_S:
                if res.reason is ExitReason.STALE_TELEMETRY:
                    res.reason = ExitReason.LINK_LOST
                    res.detail = (f"no message from the vehicle for {hb:.2f} s (heartbeat too; "
                                  f"telemetry stopped {res.detect_latency_s:.2f} s before the "
                                  f"detection)")
                return
            await asyncio.sleep(0.05)

    def _maybe_status(self, tel: Telemetry, out: PilotOutput) -> None:
        now = time.monotonic()
        if self.options.status_period_s <= 0 or now - self._last_status_s < self.options.status_period_s:
            return
        self._last_status_s = now
        stats = self.link.stats()
        self._say_repins(stats)
        self.console.live(format_status(FlightStatus(
            out.mission_time_s, out.segment_index, out.segment_count, out.segment_kind,
            out.time_left_s, out.pos_err_m, out.setpoint.thrust_norm, stats)))

    def _say_repins(self, stats: LinkStats | None = None, final: bool = False) -> None:
        """A line for each time the link re-learned the autopilot's address (it moved, e.g. a
        restarted MAVLink router: link/repin.py), said once; at the end also a note, so that
        meta.json's notes name it beside link.repins and link.repin_history."""
        stats = stats if stats is not None else self.link.stats()
        if stats.repins > self._repins_said:
            for move in stats.repin_history[-(stats.repins - self._repins_said):]:
                self.status(f"LINK: the autopilot moved, re-pinned {move}")
            self._repins_said = stats.repins
        if final and stats.repins > 0:
            self.result.notes.append(f"link re-pinned {stats.repins}x: "
                                     + ", ".join(stats.repin_history))
