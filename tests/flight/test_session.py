"""Session state machine against a scripted fake Link (no sockets)."""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time

import pytest
from bundled_configs import bundled_offboard
from fakes import Q_LEVEL, FakeLink, ScriptedPilot

from asmc_offboard.errors import CommandRejected, ConfigError, LinkTimeout, SessionInterrupted
from asmc_offboard.flight.log import COLUMNS, FlightLog, read_flight_log
from asmc_offboard.flight.session import HEARTBEAT_LOST_S, OffboardSession
from asmc_offboard.flight.types import (
    ExitReason,
    Phase,
)
from asmc_offboard.link.modes import AutopilotKind, FlightMode

# the bundled offboard.yaml's session, with the timeouts shortened for a fake link
OPTS = bundled_offboard(stream_before_s=1.0, stale_after_s=0.2, status_period_s=0.0,
                        arm_timeout_s=2.0, land_timeout_s=1.0).session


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
    assert s.result.notes == []     # saw the disarm: no "still armed ... after LAND"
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
    assert s.result.detail == "geofence: x = 6.00 m outside [-5, 5] m"
    assert link.mode is FlightMode.HOLD and s.result.handback_mode is FlightMode.HOLD
    assert sum(1 for c in link.calls if c[0] == "attitude" and c[2] == 0.42) == 6
    # HOLD asked once and confirmed; the heartbeat stays on (the controller is healthy)
    assert [(c[1], c[4]) for c in link.mode_requests()[1:]] == [(FlightMode.HOLD, True)]
    assert s.result.handback_ok and "healthy" not in link.names()
    assert link.armed          # HOLD does not wait for (or cause) a disarm


async def test_that_a_link_cut_is_detected_within_the_stale_timeout_and_stops_streaming():
    link = FakeLink(AutopilotKind.PX4)
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: setattr(link, "silent_after",
                                                                  link.samples) if n == 50 else None)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.LINK_LOST
    # lower bound: stale_after_s = 0.2 (a wait can only be longer); the upper bound is the wall
    # time of one more timed-out wait on a loaded machine (measured 0.20-0.21 s idle)
    assert 0.2 <= s.result.detect_latency_s < 1.0
    assert link.healthy is False  # companion heartbeat stopped
    assert [c for c in link.calls if c[0] == "healthy"] == [("healthy", False, link.time_boot_s)]
    cut = next(i for i, c in enumerate(link.calls) if c[0] == "healthy")
    assert "attitude" not in [c[0] for c in link.calls[cut:]]  # no stale setpoints afterwards
    # LAND was asked for exactly once, best-effort: unconfirmed, with the short timeout
    handback = link.mode_requests()[1:]                  # [0] is the OFFBOARD request
    assert [(c[1], c[3], c[4]) for c in handback] == [(FlightMode.LAND, 0.5, False)]
    assert s.result.handback_mode is FlightMode.LAND
    assert s.result.handback_ok is False                 # the request could not get through...
    assert any(n.startswith("hand-back to land failed") for n in s.result.notes)  # ...and says so
    assert "disarm" not in link.names()


class LateHeartbeatLink(FakeLink):
    """A link cut whose last HEARTBEAT came ``late_s`` after its last telemetry sample: at the
    stale limit the heartbeat still looks alive (the race a 1 Hz heartbeat cannot avoid)."""

    late_s = 0.15

    def heartbeat_age_s(self) -> float:
        if self._silent():
            cut = self._cut_at if self._cut_at is not None else self._last_rx
            return time.monotonic() - (cut + self.late_s)
        return super().heartbeat_age_s()


async def test_that_a_link_cut_just_after_a_heartbeat_is_named_link_lost_once_no_other_comes():
    # Arrange: the cut at cycle 50; at detection (0.2 s) the heartbeat is 0.05 s old
    link = LateHeartbeatLink(AutopilotKind.PX4)
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: setattr(link, "silent_after",
                                                                  link.samples) if n == 50 else None)
    # Act
    started = time.monotonic()
    s = await fly(link, pilot)
    # Assert: HOLD went out on the first guess (stale telemetry), then no heartbeat for 1.5 s
    # settled it as a link loss, with the detection latency of the first guess kept
    assert s.result.reason is ExitReason.LINK_LOST, s.result.detail
    assert "heartbeat too" in s.result.detail
    assert s.result.handback_mode is FlightMode.HOLD
    assert 0.2 <= s.result.detect_latency_s < 1.0
    assert time.monotonic() - started >= HEARTBEAT_LOST_S


async def test_that_a_heartbeat_after_a_link_lost_guess_names_it_stale_telemetry():
    # Arrange: telemetry stops at cycle 50 (the last heartbeat 0.1 s before it); the next
    # heartbeat comes 0.3 s after the detection
    link = FakeLink(AutopilotKind.PX4)
    beat = {"at": None}

    def heartbeat_age_s() -> float:
        now = time.monotonic()
        if not link._telemetry_silent():
            return 0.05
        if beat["at"] is None:
            beat["at"] = now + 0.5      # 0.2 s stale limit + 0.3 s
        return now - (link._last_rx - 0.1 if now < beat["at"] else beat["at"])

    link.heartbeat_age_s = heartbeat_age_s
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: setattr(
        link, "telemetry_silent_after", link.samples) if n == 50 else None)
    # Act
    s = await fly(link, pilot)
    # Assert: LAND was the guess (no heartbeat for 0.2 s), the heartbeat made it stale telemetry
    assert s.result.reason is ExitReason.STALE_TELEMETRY, s.result.detail
    assert "then a heartbeat" in s.result.detail
    assert s.result.handback_mode is FlightMode.LAND


async def test_that_stale_telemetry_with_a_live_heartbeat_hands_back_into_hold_once():
    # position/attitude stop after 60 flight cycles, the HEARTBEAT goes on: the vehicle is there but the
    # controller is blind -> HOLD (the autopilot holds on its own estimate), not LAND
    link = FakeLink(AutopilotKind.PX4)
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: setattr(
        link, "telemetry_silent_after", link.samples) if n == 60 else None)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.STALE_TELEMETRY
    assert "heartbeat alive" in s.result.detail
    assert pilot.n == 60
    assert 0.2 <= s.result.detect_latency_s < 1.0
    handback = link.mode_requests()[1:]
    assert [(c[1], c[3], c[4]) for c in handback] == [(FlightMode.HOLD, 0.5, False)]
    assert s.result.handback_mode is FlightMode.HOLD and s.result.handback_ok
    assert link.mode is FlightMode.HOLD and link.healthy is False
    cut = next(i for i, c in enumerate(link.calls) if c[0] == "healthy")
    assert "attitude" not in [c[0] for c in link.calls[cut:]]


async def test_that_hover_setpoints_stream_until_the_hand_back_mode_is_confirmed():
    # the autopilot confirms LAND 0.3 s of wall time after the request: until then the session
    # must keep a level hover setpoint streaming (else PX4's offboard-loss failsafe races it)
    link = FakeLink(AutopilotKind.PX4, mode_confirm_delay_s=0.3)
    s = await fly(link, ScriptedPilot(steps=20))
    assert s.result.reason is ExitReason.FINISHED and s.result.handback_ok
    req = max(i for i, c in enumerate(link.calls) if c[0] == "set_mode")
    done = max(i for i, c in enumerate(link.calls) if c[0] == "set_mode_done")
    assert link.calls[req][1] is FlightMode.LAND and link.calls[done][1] is FlightMode.LAND
    during = [c for c in link.calls[req:done] if c[0] == "attitude"]
    # 0.3 s at one sample per 2 ms is up to 150 samples; a loaded machine gets fewer, never < 5
    assert len(during) >= 5
    assert all(c[1] == Q_LEVEL and c[2] == 0.5 for c in during)   # level, MPC_THR_HOVER
    assert "attitude" not in [c[0] for c in link.calls[done:]]      # stopped once confirmed
    # the vehicle clock advanced while waiting: setpoints answered fresh samples
    assert during[-1][3] > during[0][3]


async def test_that_a_mode_confirmed_late_while_engaging_still_arms_after_it():
    link = FakeLink(AutopilotKind.PX4, mode_confirm_delay_s=0.2)
    s = await fly(link, ScriptedPilot(steps=5))
    names = link.names()
    assert names.index("set_mode_done") < names.index("arm")
    assert s.result.reason is ExitReason.FINISHED

async def test_that_an_exception_in_the_controller_lands_and_closes_the_log(tmp_path):
    link = FakeLink(AutopilotKind.PX4)
    log = FlightLog(tmp_path / "log").open()
    log.write_values([0.0] * len(COLUMNS))
    with pytest.raises(RuntimeError, match="blew up"):
        await fly(link, ScriptedPilot(steps=100, raise_at=5), log=log)
    data, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "error" and meta["handback_mode"] == "land"
    assert meta["rows"] == 1 and len(data["t_boot_s"]) == 1
    assert link.mode is FlightMode.LAND


async def test_that_an_error_lands_without_waiting_for_the_disarm():
    # after an exception the session asks for LAND and returns: it does not sit in a land wait
    # (the exception must reach the caller); LAND never disarms here, land_timeout_s is 30 s
    link = FakeLink(AutopilotKind.PX4, land_disarms=False)
    opts = dataclasses.replace(OPTS, land_timeout_s=30.0)
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="blew up"):
        await fly(link, ScriptedPilot(steps=100, raise_at=5), opts)
    assert time.monotonic() - t0 < 15.0
    assert [c[1] for c in link.mode_requests()] == [FlightMode.OFFBOARD, FlightMode.LAND]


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
    assert [(c[1], c[4]) for c in link.mode_requests()] == [(FlightMode.OFFBOARD, True),
                                                           (FlightMode.LAND, True)]
    assert not link.armed and session.result.handback_ok      # waited until it disarmed


async def test_that_one_ctrl_c_waits_for_the_landing_until_the_land_timeout():
    # LAND never disarms here: a single Ctrl-C must keep waiting for the whole land_timeout_s
    link = FakeLink(AutopilotKind.PX4, land_disarms=False)
    holder = {}
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: holder["s"].interrupt() if n == 10 else None)
    session = OffboardSession(link, OPTS, None)         # land_timeout_s = 1.0
    holder["s"] = session
    async with session:
        await session.fly(pilot)
        t0 = time.monotonic()
    waited = time.monotonic() - t0
    assert waited >= 1.0            # a lower bound: load only lengthens it
    assert any("still armed 1 s after LAND" in n for n in session.result.notes)


async def test_that_a_second_ctrl_c_cuts_the_landing_wait_short():
    link = FakeLink(AutopilotKind.PX4, land_disarms=False)
    holder = {}
    opts = dataclasses.replace(OPTS, land_timeout_s=30.0)

    def second_ctrl_c(mode):
        if mode is FlightMode.LAND:    # while handing back: the user presses Ctrl-C again
            asyncio.get_running_loop().call_soon(holder["s"].interrupt)

    link.on_set_mode = second_ctrl_c
    pilot = ScriptedPilot(steps=10_000, on_step=lambda n: holder["s"].interrupt() if n == 10 else None)
    session = OffboardSession(link, opts, None)
    holder["s"] = session
    async with session:
        await session.fly(pilot)
        t0 = time.monotonic()
    waited = time.monotonic() - t0
    # without the second Ctrl-C this waits 30 s; with it, one telemetry wait (<= 1 s) at most
    # (measured 0.00-0.01 s idle); 15 s leaves room for any load
    assert waited < 15.0
    assert session.result.reason is ExitReason.INTERRUPTED
    assert link.mode is FlightMode.LAND and link.armed      # the autopilot is still landing it


async def test_that_ardupilot_without_guid_options_bit_3_is_refused_with_a_clear_message():
    link = FakeLink(AutopilotKind.ARDUPILOT, params={"MOT_THST_HOVER": 0.39, "GUID_OPTIONS": 0})
    with pytest.raises(ConfigError, match=r"GUID_OPTIONS.*bit 3 \(value 8\).*--set-guid-options"):
        await fly(link, ScriptedPilot())
    assert "arm" not in link.names() and "set_mode" not in link.names()


async def test_that_ardupilot_guid_options_is_set_when_allowed_and_guided_is_used():
    link = FakeLink(AutopilotKind.ARDUPILOT, params={"MOT_THST_HOVER": 0.39, "GUID_OPTIONS": 1})
    opts = dataclasses.replace(OPTS, set_guid_options=True)
    s = await fly(link, ScriptedPilot(steps=3), opts)
    assert ("set_param", "GUID_OPTIONS", 9) == next(c for c in link.calls if c[0] == "set_param")[:3]
    assert next(c for c in link.calls if c[0] == "set_mode")[1] is FlightMode.GUIDED
    assert s.hover_thrust_norm == 0.39


async def test_that_a_rejected_mode_request_never_arms():
    link = FakeLink(AutopilotKind.PX4, reject_modes=[FlightMode.OFFBOARD])
    with pytest.raises(CommandRejected, match="rejected") as info:
        await fly(link, ScriptedPilot())
    assert info.value.result == 2                        # the ack's MAV_RESULT, carried through
    assert "arm" not in link.names()
    assert [c[1] for c in link.mode_requests()] == [FlightMode.OFFBOARD]  # no hand-back asked


async def test_that_ctrl_c_while_streaming_never_changes_mode_or_arms():
    link = FakeLink(AutopilotKind.PX4)
    session = OffboardSession(link, OPTS, None)
    link.on_sample = lambda n: session.interrupt() if n == 20 else None   # of the 100 needed
    with pytest.raises(SessionInterrupted, match="streaming"):
        async with session:
            await session.fly(ScriptedPilot())
    assert session.result.reason is ExitReason.INTERRUPTED
    assert "set_mode" not in link.names() and "arm" not in link.names() and not link.armed


class CtrlCOnArmLink(FakeLink):
    """Ctrl-C arrives while the 3rd (rejected) arm attempt is answered."""

    session: OffboardSession | None = None

    async def arm(self, timeout_s=3.0) -> None:
        if self.names().count("arm") == 2 and self.session is not None:
            self.session.interrupt()
        await super().arm(timeout_s)


async def test_that_ctrl_c_during_arm_retries_stops_retrying():
    link = CtrlCOnArmLink(AutopilotKind.PX4, arm_rejections=50)
    session = OffboardSession(link, OPTS, None)
    link.session = session
    with pytest.raises(SessionInterrupted, match="arming"):
        async with session:
            await session.fly(ScriptedPilot())
    attempts = link.names().count("arm")
    assert attempts == 3 and not link.armed
    assert session.result.reason is ExitReason.INTERRUPTED


async def test_that_telemetry_going_stale_while_streaming_never_arms():
    link = FakeLink(AutopilotKind.PX4, silent_after=30)     # 30 of the 100 samples needed
    session = OffboardSession(link, OPTS, None)
    with pytest.raises(LinkTimeout, match="stale"):
        async with session:
            await session.fly(ScriptedPilot())
    assert "arm" not in link.names() and not link.armed
    assert "set_mode" not in link.names()


async def test_that_stale_telemetry_with_a_live_heartbeat_while_streaming_never_arms():
    link = FakeLink(AutopilotKind.PX4, telemetry_silent_after=30)
    session = OffboardSession(link, OPTS, None)
    with pytest.raises(LinkTimeout, match="stale"):
        async with session:
            await session.fly(ScriptedPilot())
    assert "arm" not in link.names() and "set_mode" not in link.names()


@pytest.mark.parametrize("autopilot, name", [(AutopilotKind.PX4, "MPC_THR_HOVER"),
                                             (AutopilotKind.ARDUPILOT, "MOT_THST_HOVER")])
@pytest.mark.parametrize("value", [0.0, 1.0, -0.2, 1.5, math.nan, math.inf])
async def test_that_a_hover_thrust_outside_0_1_is_refused_before_anything_is_asked(
        autopilot, name, value):
    link = FakeLink(autopilot, params={name: value, "GUID_OPTIONS": 8})
    with pytest.raises(ConfigError, match=rf"{name}.*hover thrust must be in \(0, 1\)"):
        await fly(link, ScriptedPilot())
    assert "arm" not in link.names() and "set_mode" not in link.names()
    assert "attitude" not in link.names()


@pytest.mark.parametrize("value", [0.001, 0.999])
async def test_that_a_hover_thrust_just_inside_0_1_is_accepted(value):
    link = FakeLink(AutopilotKind.PX4, params={"MPC_THR_HOVER": value})
    pilot = ScriptedPilot(steps=3)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.FINISHED and pilot.began_with[1] == value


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


class RepinningLink(FakeLink):
    """A FakeLink whose counters say it re-learned the autopilot's address from sample
    ``at_sample`` on (the pymavlink backend's re-pin, link/repin.py, over real sockets:
    tests/link/test_repin.py)."""

    def __init__(self, *args, at_sample: int, **kw) -> None:
        super().__init__(*args, **kw)
        self.at_sample = at_sample

    def stats(self):
        st = super().stats()
        if self.samples < self.at_sample:
            return st
        return dataclasses.replace(st, repins=1, pinned_address="127.0.0.1:40002",
                                   repin_history=("127.0.0.1:40001 -> 127.0.0.1:40002",))


async def test_that_a_repin_of_the_link_is_said_once_and_kept_in_the_notes():
    link = RepinningLink(AutopilotKind.PX4, at_sample=200)  # streaming: ~100 samples
    lines: list[str] = []
    opts = dataclasses.replace(OPTS, status_period_s=0.01)
    s = OffboardSession(link, opts, status=lines.append)
    async with s:
        await s.fly(ScriptedPilot(steps=200))
    assert s.result.reason is ExitReason.FINISHED
    said = [line for line in lines if line.startswith("LINK:")]
    assert said == ["LINK: the autopilot moved, re-pinned 127.0.0.1:40001 -> 127.0.0.1:40002"]
    assert "link re-pinned 1x: 127.0.0.1:40001 -> 127.0.0.1:40002" in s.result.notes


async def test_that_a_repin_while_streaming_before_arming_stops_the_engage():
    # a re-pin can come before the engage stream's own stale check when stale_after_s is over
    # ~0.7 s: the samples streamed against are then not all from one sender, so never arm
    link = RepinningLink(AutopilotKind.PX4, at_sample=30)
    s = OffboardSession(link, OPTS, status=lambda line: None)
    with pytest.raises(LinkTimeout, match="re-learned its address .*40001 -> .*40002.* not engag"):
        async with s:
            await s.fly(ScriptedPilot())
    assert "arm" not in link.names() and not link.armed
    assert s.result.reason is ExitReason.LINK_LOST
