"""Session state machine against a scripted fake Link (no sockets)."""

from __future__ import annotations

import asyncio
import dataclasses
import time
from collections.abc import Sequence

from asmc_offboard.errors import CommandRejected, LinkTimeout
from asmc_offboard.link.base import CommandAck, Link, LinkStats, Telemetry
from asmc_offboard.link.modes import AutopilotKind, FlightMode, LandedState


class FakeLink(Link):
    """Telemetry every `period_s` of wall time, vehicle clock advancing `vehicle_dt_s` a sample.

    Knobs: `arm_rejections` (arm answered TEMPORARILY_REJECTED that many times), `params`,
    `silent_after` (stop all telemetry and heartbeats after that many samples: a link cut),
    `disarm_on_land` (LAND disarms the vehicle a few samples later).
    """

    def __init__(self, autopilot: AutopilotKind = AutopilotKind.PX4, *, period_s: float = 0.002,
                 vehicle_dt_s: float = 0.01, arm_rejections: int = 0,
                 params: dict[str, float] | None = None, silent_after: int | None = None,
                 reject_modes: Sequence[FlightMode] = ()) -> None:
        self.url = "fake:"
        self.autopilot = autopilot
        self.target_system, self.target_component = 1, 1
        self.period_s, self.vehicle_dt_s = period_s, vehicle_dt_s
        self.arm_rejections = arm_rejections
        self.params = dict(params or {"MPC_THR_HOVER": 0.5, "MOT_THST_HOVER": 0.39,
                                      "GUID_OPTIONS": 8})
        self.silent_after = silent_after
        self.reject_modes = set(reject_modes)
        self.calls: list[tuple] = []  # (name, args..., time_boot_s at the call)
        self.mode = FlightMode.POSITION
        self.armed = False
        self.healthy = True
        self.samples = 0
        self.time_boot_s = 0.0
        self._last_rx = time.monotonic()
        self._land_countdown: int | None = None
        self.closed = False

    def _tel(self) -> Telemetry:
        return Telemetry(self.time_boot_s, self.time_boot_s, self.time_boot_s, self._last_rx,
                         (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                         (0.0, 0.0, 0.0), self.armed, self.mode, 0, LandedState.ON_GROUND,
                         self.samples)

    def latest_telemetry(self) -> Telemetry | None:
        return self._tel() if self.samples else None

    async def next_telemetry(self, timeout_s: float) -> Telemetry:
        if self.silent_after is not None and self.samples >= self.silent_after:
            await asyncio.sleep(timeout_s)
            raise LinkTimeout(f"no telemetry within {timeout_s} s")
        await asyncio.sleep(self.period_s)
        self.samples += 1
        self.time_boot_s += self.vehicle_dt_s
        self._last_rx = time.monotonic()
        if self._land_countdown is not None:
            self._land_countdown -= 1
            if self._land_countdown <= 0:
                self.armed = False
        return self._tel()

    def telemetry_age_s(self) -> float:
        return time.monotonic() - self._last_rx

    def heartbeat_age_s(self) -> float:
        return self.telemetry_age_s()

    def stats(self) -> LinkStats:
        return LinkStats(self.samples, 0, 0, len(self.calls), 100.0, self.heartbeat_age_s(),
                         self.telemetry_age_s(), self.samples)

    async def request_message_interval(self, message, rate_hz, timeout_s=3.0) -> None:
        self.calls.append(("interval", message, rate_hz, self.time_boot_s))

    def set_healthy(self, healthy: bool) -> None:
        self.healthy = healthy
        self.calls.append(("healthy", healthy, self.time_boot_s))

    async def get_param(self, name, timeout_s=3.0):
        self.calls.append(("get_param", name, self.time_boot_s))
        if name not in self.params:   # a real autopilot does not answer for a missing name
            raise LinkTimeout(f"no PARAM_VALUE for {name}")
        return self.params[name]

    async def set_param(self, name, value, timeout_s=3.0):
        self.calls.append(("set_param", name, value, self.time_boot_s))
        self.params[name] = value
        return value

    async def command_long(self, command, params=(), timeout_s=3.0) -> CommandAck:
        self.calls.append(("command_long", command, tuple(params), self.time_boot_s))
        return CommandAck(command, 0, "MAV_RESULT_ACCEPTED")

    def _silent(self) -> bool:
        return self.silent_after is not None and self.samples >= self.silent_after

    async def set_mode(self, mode, timeout_s=3.0, confirm=True) -> None:
        self.calls.append(("set_mode", mode, self.time_boot_s))
        if self._silent():
            await asyncio.sleep(timeout_s)
            raise LinkTimeout(f"no ack for DO_SET_MODE within {timeout_s} s")
        if mode in self.reject_modes:
            raise CommandRejected(f"DO_SET_MODE {mode.value} rejected")
        self.mode = mode
        if mode is FlightMode.LAND and self.armed:
            self._land_countdown = 5

    async def arm(self, timeout_s=3.0) -> None:
        self.calls.append(("arm", self.time_boot_s))
        if self.arm_rejections > 0:
            self.arm_rejections -= 1
            raise CommandRejected("arm: MAV_RESULT_TEMPORARILY_REJECTED")
        self.armed = True

    async def disarm(self, timeout_s=3.0, force=False) -> None:
        self.calls.append(("disarm", self.time_boot_s))
        self.armed = False

    async def send_attitude_target(self, q_enu_flu, thrust_norm) -> None:
        self.calls.append(("attitude", tuple(q_enu_flu), thrust_norm, self.time_boot_s))

    async def send_rates_target(self, rates_flu_rad_s, thrust_norm) -> None:
        self.calls.append(("rates", tuple(rates_flu_rad_s), thrust_norm, self.time_boot_s))

    async def close(self) -> None:
        self.closed = True

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]


# ----------------------------------------------------------------------------- tests


import pytest

from asmc_offboard.errors import ConfigError
from asmc_offboard.flightlog import COLUMNS, FlightLog, read_flight_log
from asmc_offboard.session import (
    CommandLevel,
    ExitReason,
    OffboardSession,
    Phase,
    PilotOutput,
    SessionInterrupted,
    SessionOptions,
    Setpoint,
)

OPTS = SessionOptions(stream_before_s=1.0, stale_after_s=0.2, status_period_s=0.0,
                      arm_timeout_s=2.0, land_timeout_s=1.0)
Q_LEVEL = (1.0, 0.0, 0.0, 0.0)


class ScriptedPilot:
    """Returns attitude setpoints; finishes after `steps`, breaches at `breach_at`."""

    def __init__(self, steps: int = 20, breach_at: int | None = None, raise_at: int | None = None,
                 on_step=None) -> None:
        self.steps, self.breach_at, self.raise_at, self.on_step = steps, breach_at, raise_at, on_step
        self.n = 0
        self.began_with = None

    def begin(self, tel, hover_thrust_norm):
        self.began_with = (tel.sample_index, hover_thrust_norm)

    def step(self, tel, link_age_s):
        self.n += 1
        if self.on_step:
            self.on_step(self.n)
        if self.raise_at == self.n:
            raise RuntimeError("controller blew up")
        breach = "geofence: x = 6.00 m outside [-5, 5] m" if self.breach_at == self.n else None
        return PilotOutput(Setpoint(CommandLevel.ATTITUDE, 0.42, q_enu_flu=Q_LEVEL),
                           finished=self.n >= self.steps, breach=breach, pos_err_m=0.01)


async def fly(link, pilot, opts=OPTS, log=None):
    session = OffboardSession(link, opts, log)
    async with session:
        await session.fly(pilot)
    return session


async def test_that_setpoints_stream_for_a_second_of_vehicle_time_before_the_mode_request():
    link = FakeLink(AutopilotKind.PX4)
    await fly(link, ScriptedPilot())
    first_sp = next(c for c in link.calls if c[0] == "attitude")
    mode = next(c for c in link.calls if c[0] == "set_mode")
    arm = next(c for c in link.calls if c[0] == "arm")
    assert mode[1] is FlightMode.OFFBOARD
    assert mode[2] - first_sp[3] >= 1.0 - 1e-9
    assert link.calls.index(mode) < link.calls.index(arm)
    # the idle setpoint before arming is level with zero thrust
    assert first_sp[1] == pytest.approx(Q_LEVEL) and first_sp[2] == 0.0


async def test_that_a_finished_mission_hands_back_into_land_and_waits_for_disarm():
    link = FakeLink(AutopilotKind.PX4)
    pilot = ScriptedPilot(steps=15)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.FINISHED
    assert s.result.handback_mode is FlightMode.LAND and s.result.handback_ok
    assert link.mode is FlightMode.LAND and not link.armed
    assert pilot.n == 15 and s.result.cycles == 15
    assert [p for p in s.result.phases] == [Phase.PREFLIGHT, Phase.STREAMING, Phase.ENGAGING,
                                            Phase.ARMING, Phase.FLYING, Phase.HANDING_BACK,
                                            Phase.DONE]
    assert ("get_param", "MPC_THR_HOVER") == link.calls[[c[0] for c in link.calls]
                                                        .index("get_param")][:2]
    assert pilot.began_with[1] == 0.5
    # pilot setpoints (thrust 0.42) were sent once per cycle
    assert sum(1 for c in link.calls if c[0] == "attitude" and c[2] == 0.42) == 15


async def test_that_a_temporarily_rejected_arm_is_retried():
    link = FakeLink(AutopilotKind.PX4, arm_rejections=2)
    s = await fly(link, ScriptedPilot(steps=3))
    assert link.names().count("arm") == 3
    assert s.result.reason is ExitReason.FINISHED


async def test_that_a_safety_breach_ends_offboard_into_hold_without_sending_the_breaching_setpoint():
    link = FakeLink(AutopilotKind.PX4)
    s = await fly(link, ScriptedPilot(steps=100, breach_at=7))
    assert s.result.reason is ExitReason.SAFETY_BREACH
    assert "geofence" in s.result.detail
    assert link.mode is FlightMode.HOLD and s.result.handback_mode is FlightMode.HOLD
    assert sum(1 for c in link.calls if c[0] == "attitude" and c[2] == 0.42) == 6


async def test_that_a_link_cut_is_detected_within_the_stale_timeout_and_stops_streaming():
    link = FakeLink(AutopilotKind.PX4)
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: setattr(link, "silent_after",
                                                                  link.samples) if n == 50 else None)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.LINK_LOST
    assert 0.2 <= s.result.detect_latency_s < 1.0
    assert link.healthy is False  # companion heartbeat stopped
    cut = next(i for i, c in enumerate(link.calls) if c[0] == "healthy")
    assert "attitude" not in [c[0] for c in link.calls[cut:]]  # no stale setpoints afterwards
    assert s.result.handback_ok is False  # the LAND request could not get through


async def test_that_an_exception_in_the_controller_lands_and_closes_the_log(tmp_path):
    link = FakeLink(AutopilotKind.PX4)
    log = FlightLog(tmp_path / "log").open()
    log.write([0.0] * len(COLUMNS))
    with pytest.raises(RuntimeError, match="blew up"):
        await fly(link, ScriptedPilot(steps=100, raise_at=5), log=log)
    data, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "error" and meta["handback_mode"] == "land"
    assert meta["rows"] == 1 and len(data["t_boot_s"]) == 1
    assert link.mode is FlightMode.LAND


async def test_that_interrupt_lands():
    link = FakeLink(AutopilotKind.PX4)
    holder = {}
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: holder["s"].interrupt() if n == 30 else None)
    session = OffboardSession(link, OPTS, None)
    holder["s"] = session
    async with session:
        await session.fly(pilot)
    assert session.result.reason is ExitReason.INTERRUPTED
    assert link.mode is FlightMode.LAND and pilot.n == 30


async def test_that_ardupilot_without_guid_options_bit_3_is_refused_with_a_clear_message():
    link = FakeLink(AutopilotKind.ARDUPILOT, params={"MOT_THST_HOVER": 0.39, "GUID_OPTIONS": 0})
    with pytest.raises(ConfigError, match=r"GUID_OPTIONS.*bit 3 \(value 8\).*--set-guid-options"):
        await fly(link, ScriptedPilot())
    assert "arm" not in link.names() and "set_mode" not in link.names()


async def test_that_ardupilot_guid_options_is_set_when_allowed_and_guided_is_used():
    link = FakeLink(AutopilotKind.ARDUPILOT, params={"MOT_THST_HOVER": 0.39, "GUID_OPTIONS": 1})
    opts = SessionOptions(**{**OPTS.__dict__, "set_guid_options": True})
    s = await fly(link, ScriptedPilot(steps=3), opts)
    assert ("set_param", "GUID_OPTIONS", 9) == next(c for c in link.calls if c[0] == "set_param")[:3]
    assert next(c for c in link.calls if c[0] == "set_mode")[1] is FlightMode.GUIDED
    assert s.hover_thrust_norm == 0.39


async def test_that_a_rejected_mode_request_never_arms():
    link = FakeLink(AutopilotKind.PX4, reject_modes=[FlightMode.OFFBOARD])
    with pytest.raises(Exception, match="rejected"):
        await fly(link, ScriptedPilot())
    assert "arm" not in link.names()
    assert link.mode is not FlightMode.LAND  # never armed: nothing to hand back


async def test_that_ctrl_c_while_streaming_never_changes_mode_or_arms():
    link = FakeLink(AutopilotKind.PX4)
    session = OffboardSession(link, OPTS, None)
    asyncio.get_running_loop().call_later(0.05, session.interrupt)
    with pytest.raises(SessionInterrupted, match="streaming"):
        async with session:
            await session.fly(ScriptedPilot())
    assert session.result.reason is ExitReason.INTERRUPTED
    assert "set_mode" not in link.names() and "arm" not in link.names() and not link.armed


async def test_that_ctrl_c_during_arm_retries_stops_retrying():
    link = FakeLink(AutopilotKind.PX4, arm_rejections=50)
    session = OffboardSession(link, OPTS, None)
    asyncio.get_running_loop().call_later(0.6, session.interrupt)
    with pytest.raises(SessionInterrupted, match="arming"):
        async with session:
            await session.fly(ScriptedPilot())
    attempts = link.names().count("arm")
    assert 1 <= attempts < 10 and not link.armed
    assert session.result.reason is ExitReason.INTERRUPTED


async def test_that_telemetry_going_stale_while_streaming_never_arms():
    link = FakeLink(AutopilotKind.PX4, silent_after=30)     # 30 of the 100 samples needed
    session = OffboardSession(link, OPTS, None)
    with pytest.raises(LinkTimeout, match="stale"):
        async with session:
            await session.fly(ScriptedPilot())
    assert "arm" not in link.names() and not link.armed


class DenyingLink(FakeLink):
    """ArduPilot's answers to stopping streams it does not send here (DENIED) or a real failure."""

    def __init__(self, *a, result: int = 2, **kw) -> None:
        super().__init__(*a, **kw)
        self.result = result

    async def request_message_interval(self, message, rate_hz, timeout_s=3.0) -> None:
        await super().request_message_interval(message, rate_hz, timeout_s)
        if message == "ODOMETRY" and rate_hz <= 0:
            raise CommandRejected(f"command 511 rejected: result {self.result}", 511,
                                  self.result, "MAV_RESULT_X")


async def test_that_a_denied_stream_stop_is_recorded_but_not_a_note():
    link = DenyingLink(AutopilotKind.ARDUPILOT, result=2)        # MAV_RESULT_DENIED
    opts = dataclasses.replace(OPTS, streams_off=("ODOMETRY", "ATTITUDE"))
    s = await fly(link, ScriptedPilot(steps=5), opts)
    assert s.result.reason is ExitReason.FINISHED
    assert s.result.streams_kept == ["ODOMETRY"]
    assert not any("ODOMETRY" in n for n in s.result.notes)


async def test_that_a_stream_stop_that_is_temporarily_rejected_is_a_note():
    link = DenyingLink(AutopilotKind.ARDUPILOT, result=1)        # TEMPORARILY_REJECTED
    opts = dataclasses.replace(OPTS, streams_off=("ODOMETRY",))
    s = await fly(link, ScriptedPilot(steps=5), opts)
    assert s.result.streams_kept == []
    assert any("could not stop ODOMETRY" in n for n in s.result.notes)


async def test_that_requested_pilot_parameters_are_read_and_handed_to_the_pilot():
    link = FakeLink(AutopilotKind.PX4, params={"MPC_THR_HOVER": 0.5, "MC_ROLL_P": 6.5})
    pilot = ScriptedPilot(steps=5)
    got = {}
    pilot.configure = lambda params, autopilot: got.update(params=params, ap=autopilot)
    opts = dataclasses.replace(OPTS, pilot_params=("MC_ROLL_P", "MC_PITCH_P"))
    s = await fly(link, pilot, opts)
    assert got == {"params": {"MC_ROLL_P": 6.5}, "ap": AutopilotKind.PX4}
    assert any("MC_PITCH_P" in n for n in s.result.notes)      # absent: a note, not a failure
