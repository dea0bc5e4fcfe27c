"""The operator always wins: a mode or armed state the session did not ask for ends the flight at
the heartbeat that shows it, and nothing is commanded or handed back afterwards
(flight/ownership.py, flight/session.py)."""

from __future__ import annotations

import dataclasses
import json

import pytest
from bundled_configs import bundled_offboard
from fakes import FakeLink, ScriptedPilot

from asmc_offboard.errors import VehicleAlreadyArmed, VehicleTakenOver
from asmc_offboard.flight.log import FlightLog
from asmc_offboard.flight.ownership import OwnershipWatch, TakeoverKind
from asmc_offboard.flight.session import OffboardSession
from asmc_offboard.flight.types import ExitReason, Phase
from asmc_offboard.link.base import VehicleState
from asmc_offboard.link.modes import AutopilotKind, FlightMode, mode_label, px4_custom_mode

OPTS = bundled_offboard(stream_before_s=1.0, stale_after_s=0.2, status_period_s=0.0,
                        arm_timeout_s=2.0, land_timeout_s=1.0).session


def hb(mode: FlightMode, armed: bool, index: int = 1, custom: int = 0) -> VehicleState:
    return VehicleState(mode, custom, armed, 100.0 + index, index)


# ---------------------------------------------------------------- the watch (pure)

def test_that_the_watch_checks_nothing_until_told_what_to_expect():
    w = OwnershipWatch(AutopilotKind.PX4)
    assert w.check(hb(FlightMode.RETURN, True)) is None


def test_that_preflight_only_checks_the_armed_state_found_at_connect():
    w = OwnershipWatch(AutopilotKind.PX4)
    w.expect("preflight", None, False)
    assert w.check(hb(FlightMode.POSITION, False)) is None
    assert w.check(hb(FlightMode.HOLD, False, 2)) is None  # any mode before ours is confirmed
    t = w.check(hb(FlightMode.HOLD, True, 3))
    assert t is not None and t.kind is TakeoverKind.ARMED and t.heartbeat_index == 3


@pytest.mark.parametrize("mode, armed, kind", [
    (FlightMode.RETURN, True, TakeoverKind.MODE_CHANGED),
    (FlightMode.HOLD, True, TakeoverKind.MODE_CHANGED),
    (FlightMode.OFFBOARD, False, TakeoverKind.DISARMED),
    (FlightMode.LAND, False, TakeoverKind.DISARMED),  # a disarm outranks the mode it came with
])
def test_that_in_flight_another_mode_or_a_disarm_is_a_takeover(mode, armed, kind):
    w = OwnershipWatch(AutopilotKind.PX4)
    w.expect("flying", FlightMode.OFFBOARD, True)
    assert w.check(hb(FlightMode.OFFBOARD, True)) is None
    t = w.check(hb(mode, armed, 2))
    assert t is not None and t.kind is kind and t.phase == "flying"
    assert t.expected_mode is FlightMode.OFFBOARD


def test_that_a_takeover_is_reported_once_and_not_after_the_watch_stops():
    w = OwnershipWatch(AutopilotKind.ARDUPILOT)
    w.expect("flying", FlightMode.GUIDED, True)
    assert w.check(hb(FlightMode.HOLD, True, 1)) is not None
    assert w.check(hb(FlightMode.RETURN, True, 2)) is None
    w2 = OwnershipWatch(AutopilotKind.ARDUPILOT)
    w2.expect("flying", FlightMode.GUIDED, True)
    w2.stop()   # the hand-back asks for modes itself
    assert w2.check(hb(FlightMode.LAND, True)) is None


def test_that_the_takeover_names_the_mode_as_the_autopilot_does():
    w = OwnershipWatch(AutopilotKind.PX4)
    w.expect("flying", FlightMode.OFFBOARD, True)
    t = w.check(VehicleState(FlightMode.RETURN, px4_custom_mode(4, 5), True, 7.0, 9))
    assert t.mode_name == "AUTO.RTL"
    assert "left OFFBOARD for AUTO.RTL during flying" in t.describe()
    assert mode_label(AutopilotKind.ARDUPILOT, 5) == "LOITER"
    assert mode_label(AutopilotKind.PX4, px4_custom_mode(4, 3)) == "AUTO.LOITER"
    assert mode_label(AutopilotKind.PX4, px4_custom_mode(3)) == "POSCTL"


# ---------------------------------------------------------------- the session

async def fly(link, pilot, opts=OPTS, log=None):
    session = OffboardSession(link, opts, log, status=lambda line: None)
    try:
        async with session:
            await session.fly(pilot)
    except VehicleTakenOver:
        pass
    return session


def operator_switches(link: FakeLink, mode: FlightMode, after_steps: int):
    """An operator on another link: the vehicle's mode changes under the flight."""
    def on_step(n):
        if n == after_steps:
            link.mode = mode
    return on_step


@pytest.mark.parametrize("autopilot, mode", [(AutopilotKind.PX4, FlightMode.RETURN),
                                             (AutopilotKind.PX4, FlightMode.HOLD),
                                             (AutopilotKind.ARDUPILOT, FlightMode.HOLD),
                                             (AutopilotKind.ARDUPILOT, FlightMode.LAND)])
async def test_that_an_operators_mode_ends_the_flight_and_nothing_is_commanded_after_it(
        autopilot, mode):
    link = FakeLink(autopilot)
    pilot = ScriptedPilot(steps=500)
    pilot.on_step = operator_switches(link, mode, 20)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.OPERATOR_TAKEOVER
    assert s.result.takeover.kind is TakeoverKind.MODE_CHANGED
    assert s.result.takeover.mode is mode
    # the flight ended at the first heartbeat after the switch (one every 5 samples)
    assert 20 <= s.result.cycles <= 20 + link.heartbeat_every
    # no mode, arm or disarm request after it, and the hand-back did not run
    assert link.relinquished is not None
    assert [c for c in link.after_relinquish if c not in ("attitude", "rates")] == []
    assert link.withheld <= 1   # at most the setpoint of the cycle in flight
    modes_asked = [c[1] for c in link.mode_requests()]
    assert modes_asked == [FlightMode.OFFBOARD if autopilot is AutopilotKind.PX4
                           else FlightMode.GUIDED]
    assert s.result.handback_mode is None and link.mode is mode


async def test_that_a_disarm_we_did_not_ask_for_ends_the_flight_as_its_own_reason():
    link = FakeLink(AutopilotKind.PX4)
    pilot = ScriptedPilot(steps=500)

    def kill(n):
        if n == 12:
            link.armed = False   # a kill switch
    pilot.on_step = kill
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.VEHICLE_DISARMED
    assert s.result.handback_mode is None
    assert not [c for c in link.calls if c[0] in ("set_mode", "disarm")][1:]


async def test_that_a_failsafe_is_named_by_the_autopilots_last_words(tmp_path):
    link = FakeLink(AutopilotKind.ARDUPILOT)
    pilot = ScriptedPilot(steps=500)

    def failsafe(n):
        if n == 15:
            link.say("Battery 1 is low 10.20V used 0 mAh")
            link.say("Battery Failsafe")
            link.mode = FlightMode.RETURN
    pilot.on_step = failsafe
    log = FlightLog(tmp_path, {"mission": "t"}).open()
    s = await fly(link, pilot, log=log)
    assert s.result.reason is ExitReason.OPERATOR_TAKEOVER
    assert "Battery Failsafe" in s.result.detail
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["exit_reason"] == "operator_takeover"
    assert meta["takeover"]["kind"] == "mode_changed"
    assert meta["takeover"]["phase"] == "flying"
    assert [t["text"] for t in meta["takeover"]["statustexts"]][-1] == "Battery Failsafe"
    assert meta["handback_mode"] is None


async def test_that_a_mode_change_while_arming_ends_it_before_the_flight():
    link = FakeLink(AutopilotKind.PX4, arm_rejections=100)   # PX4 keeps saying "not yet"

    def on_sample(n):
        done = [c for c in link.calls if c[0] == "set_mode_done"]
        if done and len([c for c in link.calls if c[0] == "arm"]) >= 2:
            link.mode = FlightMode.POSITION   # the RC pilot flips the mode switch
    link.on_sample = on_sample
    opts = dataclasses.replace(OPTS, arm_timeout_s=10.0)
    s = await fly(link, ScriptedPilot(), opts)
    assert s.result.reason is ExitReason.OPERATOR_TAKEOVER
    assert s.result.takeover.phase == Phase.ARMING.value
    assert Phase.FLYING not in s.result.phases
    assert not link.armed and s.result.handback_mode is None
    # no mode request and no further arm attempt once the heartbeat showed the pilot's mode
    assert "set_mode" not in link.after_relinquish and "arm" not in link.after_relinquish


async def test_that_an_armed_vehicle_is_refused_without_the_flag():
    link = FakeLink(AutopilotKind.PX4)
    link.armed, link.mode, link.samples = True, FlightMode.POSITION, 1   # flown by hand
    session = OffboardSession(link, OPTS, None, status=lambda line: None)
    with pytest.raises(VehicleAlreadyArmed, match="already armed.*--take-over-armed"):
        async with session:
            await session.fly(ScriptedPilot())
    # nothing was asked of it: no mode, no arming, no setpoint, no hand-back
    assert not [c for c in link.calls if c[0] in ("set_mode", "arm", "attitude", "disarm")]
    assert link.mode is FlightMode.POSITION and link.armed


async def test_that_with_the_flag_an_armed_vehicle_is_taken_over_where_it_is():
    link = FakeLink(AutopilotKind.PX4, pos_enu_m=(3.0, -2.0, 5.0))
    link.armed, link.mode, link.samples = True, FlightMode.POSITION, 1
    pilot = ScriptedPilot(steps=10)
    opts = dataclasses.replace(OPTS, take_over_armed=True)
    s = await fly(link, pilot, opts)
    assert s.result.reason is ExitReason.FINISHED
    assert "arm" not in link.names()   # already armed: no arm command
    first_sp = next(c for c in link.calls if c[0] == "attitude")
    assert first_sp[2] == pytest.approx(0.5)   # hover thrust before the mode, never idle
    assert pilot.began_with is not None


async def test_that_a_takeover_after_the_flight_ended_is_not_fought_by_the_hand_back():
    """The watch stops when the hand-back begins: its own LAND is not a takeover."""
    link = FakeLink(AutopilotKind.PX4)
    s = await fly(link, ScriptedPilot(steps=12))
    assert s.result.reason is ExitReason.FINISHED and s.result.takeover is None
    assert s.result.handback_mode is FlightMode.LAND and s.result.handback_ok


async def test_that_a_failsafe_naming_itself_just_after_the_heartbeat_is_still_named():
    """Real ArduPilot SITL: 'Battery Failsafe' arrived in the same burst as, but after, the
    HEARTBEAT that showed RTL; the exit detail must still carry it."""
    class LateWords(FakeLink):
        def heartbeat(self, mode, armed):
            super().heartbeat(mode, armed)
            if mode is FlightMode.RETURN:
                self.say("Battery Failsafe")

    link = LateWords(AutopilotKind.ARDUPILOT)
    pilot = ScriptedPilot(steps=500)
    pilot.on_step = operator_switches(link, FlightMode.RETURN, 10)
    s = await fly(link, pilot)
    assert s.result.reason is ExitReason.OPERATOR_TAKEOVER
    assert "Battery Failsafe" in s.result.detail
    assert [t.text for t in s.result.takeover.statustexts] == ["Battery Failsafe"]
