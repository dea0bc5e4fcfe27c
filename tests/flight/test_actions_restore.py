"""restore_params on the exits that are not a finished mission, and an action still waiting when
the flight ends: whole flights over `SimLink` (the core's simulated vehicle behind the Link
interface, tests/fakes.py), so the exits can be forced (a tilt that breaches, a link that dies)."""

from __future__ import annotations

import asyncio

import pytest
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle
from fakes import SimLink, replace_state

from asmc_offboard.flight.log import read_flight_log
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.modes import FlightMode
from asmc_offboard.mission import compile_mission

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()
OFFBOARD = bundled_offboard(status_period_s=0.0, stream_before_s=1.0)
DOC = {"name": "restore",
       "safety": {"geofence_enu_m": {"x": [-2, 2], "y": [-2, 2], "z": [-0.5, 3]},
                  "max_tilt_deg": 30},
       "segments": [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
                    {"kind": "hold", "duration_s": 8.0},
                    {"kind": "land", "speed_m_s": 0.5}],
       "actions": [{"at_s": 4.0, "set_param": {"name": "SIH_MASS", "value": 1.3}},
                   {"at_s": 5.0, "set_param": {"name": "SIH_T_MAX", "value": 4.0}},
                   {"at_s": 11.0, "gripper": "grab"}]}


def _link(**kw) -> SimLink:
    link = SimLink(**kw)
    link.params.update({"SIH_MASS": 1.0, "SIH_T_MAX": 5.0})
    return link


async def _fly(link: SimLink, tmp_path):
    mission = compile_mission(DOC, "restore.yaml")
    result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                  tmp_path / "log", handle_signals=False,
                                  controller=CONTROLLER, vehicle=VEHICLE)
    return result, read_flight_log(tmp_path / "log")[1]


async def test_that_a_safety_breach_still_restores_every_parameter_the_actions_set_last_first(
        tmp_path):
    def tilt_at_7s(tel):
        return replace_state(tel, euler_rad=(0.7, 0.0, 0.0)) if tel.time_boot_s >= 8.0 else tel
    link = _link(tamper=tilt_at_7s)
    result, meta = await _fly(link, tmp_path)
    assert result.reason is ExitReason.SAFETY_BREACH and link.modes[-1] is FlightMode.HOLD
    assert [a["result"] for a in meta["actions"]] == ["accepted", "accepted", "not_sent"]
    assert meta["actions"][2]["detail"] == "not sent: the flight ended first"
    assert meta["actions"][2]["sent_s"] is None and meta["actions"][2]["ack_s"] is None
    assert [(p["name"], p["value"], p["result"]) for p in meta["params_restored"]] == [
        ("SIH_T_MAX", 5.0, "accepted"), ("SIH_MASS", 1.0, "accepted")]
    assert link.params["SIH_MASS"] == 1.0 and link.params["SIH_T_MAX"] == 5.0
    sets = link.param_sets
    assert [c[:2] for c in sets] == [("SIH_MASS", 1.3), ("SIH_T_MAX", 4.0), ("SIH_T_MAX", 5.0),
                                     ("SIH_MASS", 1.0)]
    assert sets[1][2] - sets[0][2] == pytest.approx(1.0, abs=0.05)  # 1 s apart


async def test_that_a_lost_link_leaves_the_parameters_and_says_why(tmp_path):
    link = _link(silent_after_s=7.0)
    result, meta = await _fly(link, tmp_path)
    assert result.reason is ExitReason.LINK_LOST
    assert [a["result"] for a in meta["actions"][:2]] == ["accepted", "accepted"]
    restored = meta["params_restored"]
    assert [p["result"] for p in restored] == ["not_sent", "not_sent"]
    assert restored[0]["detail"].startswith("link lost (no heartbeat for ")
    assert link.params["SIH_MASS"] == 1.3     # nothing was sent after the loss


async def test_that_an_action_unanswered_when_the_flight_ends_is_a_timeout(tmp_path):
    link = _link()
    answered = asyncio.Event()

    async def never_acked(command, params=(), timeout_s=3.0):
        await asyncio.sleep(600.0)   # an ack that never comes: the flight's end cancels it
        answered.set()
        raise AssertionError("not reached")
    link.command_long = never_acked
    doc_actions = DOC["actions"]
    DOC["actions"] = [{"at_s": 11.9, "gripper": "grab"}]   # due in the land segment's end
    try:
        result, meta = await _fly(link, tmp_path)
    finally:
        DOC["actions"] = doc_actions
    assert result.reason is ExitReason.FINISHED
    (rec,) = meta["actions"]
    assert rec["result"] == "timeout" and rec["ack_s"] is None
    assert rec["sent_s"] is not None and rec["sent_s"] >= 11.9
    assert rec["detail"] == "no answer before the flight ended"
    assert not answered.is_set() and meta["params_restored"] == []


async def test_that_a_heartbeat_0_8_s_old_is_a_live_link_and_the_parameters_are_restored(
        tmp_path):
    """Real ArduPilot, wind 10 m/s: its 1 Hz heartbeat was 0.6-0.9 s old when the flight ended,
    which the restore took for a lost link: SIM_WIND_SPD stayed at 10 m/s after 8 of 20 flights
    (its LAND never disarmed in that wind). A link is lost after HEARTBEAT_LOST_S, not at the
    0.5 s telemetry limit."""
    link = _link()
    link.heartbeat_age_s = lambda: 0.8
    result, meta = await _fly(link, tmp_path)
    assert result.reason is ExitReason.FINISHED
    assert [p["result"] for p in meta["params_restored"]] == ["accepted", "accepted"]
    assert link.params["SIH_MASS"] == 1.0 and link.params["SIH_T_MAX"] == 5.0
