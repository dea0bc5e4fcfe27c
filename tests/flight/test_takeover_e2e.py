"""The operator always wins, end to end: the offboard controller flies the mock vehicle in its own
process over the real pymavlink link while an operator on a second link (PX4's GCS port, ArduPilot's
SERIAL1, as on the real SITLs) takes the vehicle, or the autopilot's own failsafe does. From the
product's tlog: after the HEARTBEAT that showed the change, no mode / arm / disarm command and no
further setpoint; from the mock's trajectory log: the operator's mode held to the end.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import pytest
from conftest_mock import Client
from e2e_flight import CIRCLE, ROOT, fly

from asmc_offboard.flight.log import TLOG_NAME, read_flight_log
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import COMPANION_COMPONENT_ID
from asmc_offboard.link.loopback import loopback_urls
from asmc_offboard.link.modes import (
    AutopilotKind,
    FlightMode,
    decode_mode,
    encode_mode,
    offboard_mode,
)
from asmc_offboard.link.params import encode_param_value

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(180)]
DO_SET_MODE, ARM_DISARM = 176, 400
MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32 = 6, 9
# the mock sends HEARTBEAT at 1 Hz of its sim time (and at once on a change); the brief's bound
# is one heartbeat period + 0.2 s of wall time from the change to our last setpoint
REACTION_BOUND_S = 1.2


def operator_link(autopilot: AutopilotKind) -> tuple[str, str]:
    """(the mock's --connect for its second link, the operator's URL): PX4 sends to a GCS port
    (udp 14550 on SITL), ArduPilot serves SERIAL1 (tcp 5762)."""
    return loopback_urls("udp" if autopilot is AutopilotKind.PX4 else "tcp")


def operator(url: str) -> Client:
    c = Client(url)
    c.hello()
    return c


def set_param(c: Client, autopilot: AutopilotKind, name: str, value: float, ptype: int) -> None:
    wire = encode_param_value(value, ptype, autopilot)
    c.param_set(name, wire, ptype)


def mode_params(autopilot: AutopilotKind, mode: FlightMode) -> tuple[float, float, float]:
    cmd = encode_mode(autopilot, mode)
    return cmd.param1_base_mode, cmd.param2_custom_mode, cmd.param3_custom_sub_mode


def after_takeover(autopilot: AutopilotKind, tlog: Path, taken: FlightMode):
    """From the tlog: (time of the first vehicle HEARTBEAT in ``taken`` mode after we flew,
    our messages after it, the time of our last SET_ATTITUDE_TARGET)."""
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(str(tlog))
    flying, hb_t, ours_after, last_sp = False, None, [], None
    while (m := conn.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            continue
        t = m._timestamp
        if m.get_srcComponent() == COMPANION_COMPONENT_ID:
            if m.get_type() == "SET_ATTITUDE_TARGET":
                last_sp = t
            if hb_t is not None:
                ours_after.append(m)
            continue
        if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
            mode = decode_mode(autopilot, m.custom_mode)
            if mode is offboard_mode(autopilot) and m.base_mode & 128:
                flying = True
            elif flying and hb_t is None and mode is taken:
                hb_t = t
    return hb_t, ours_after, last_sp


def modes_after(mock, t_from_s: float) -> set[str]:
    return {r["mode"] for r in mock.rows() if float(r["t_s"]) >= t_from_s}


async def take_over_when(link, condition, action) -> None:
    """Wait (polling the product's own telemetry) until ``condition(tel)``, then run the
    blocking ``action`` in a thread, as an operator at a ground station would act."""
    while True:
        tel = link.latest_telemetry()
        if tel is not None and condition(tel):
            break
        await asyncio.sleep(0.02)
    await asyncio.to_thread(action)


def in_the_circle(tel) -> bool:
    return tel.armed and tel.pos_enu_m[2] > 1.05   # climbing the rising circle


CASES = [(AutopilotKind.PX4, FlightMode.RETURN), (AutopilotKind.PX4, FlightMode.HOLD),
         (AutopilotKind.ARDUPILOT, FlightMode.RETURN), (AutopilotKind.ARDUPILOT, FlightMode.HOLD)]


@pytest.mark.parametrize("autopilot, taken", CASES,
                         ids=[f"{a.value}-{m.value}" for a, m in CASES])
async def test_that_an_operators_mode_from_a_second_link_ends_the_flight_and_holds(
        mock_factory, tmp_path, autopilot, taken):
    mock_side, op_url = operator_link(autopilot)
    mock = mock_factory(autopilot, extra=["--connect", mock_side])
    op = await asyncio.to_thread(operator, op_url)
    try:
        def switch() -> None:
            assert op.ack(DO_SET_MODE, *mode_params(autopilot, taken)) == 0
        result, (tel, mode_at_end) = await fly(
            mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log",
            during=lambda link: take_over_when(link, in_the_circle, switch))
    finally:
        op.close()
    assert result.reason is ExitReason.OPERATOR_TAKEOVER, result.detail
    assert result.takeover.mode is taken and result.handback_mode is None
    hb_t, ours_after, last_sp = after_takeover(autopilot, tmp_path / "log" / TLOG_NAME, taken)
    assert hb_t is not None, "no HEARTBEAT with the operator's mode in the tlog"
    commands = [m for m in ours_after if m.get_type() in ("COMMAND_LONG", "COMMAND_INT",
                                                          "SET_MODE", "PARAM_SET")]
    assert commands == [], f"commands after the takeover: {commands}"
    assert [m for m in ours_after if m.get_type() == "SET_ATTITUDE_TARGET"] == []
    assert last_sp is not None and last_sp - hb_t <= REACTION_BOUND_S
    print(f"\n{autopilot.value} {taken.value}: last setpoint {last_sp - hb_t:+.3f} s after the "
          f"HEARTBEAT that showed {result.takeover.mode_name}")
    # the operator's mode held: the product did not take the vehicle back
    assert mode_at_end is taken
    _, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "operator_takeover" and meta["handback_mode"] is None
    assert meta["takeover"]["mode"] == result.takeover.mode_name
    assert meta["link"]["setpoints_withheld"] <= 1


async def test_that_px4s_geofence_failsafe_is_yielded_to(mock_factory, tmp_path):
    autopilot = AutopilotKind.PX4
    mock_side, op_url = operator_link(autopilot)
    mock = mock_factory(autopilot, extra=["--connect", mock_side])
    op = await asyncio.to_thread(operator, op_url)
    try:   # a 1.4 m ceiling and Return on breach: the rising circle climbs through it
        await asyncio.to_thread(set_param, op, autopilot, "GF_MAX_VER_DIST", 1.4,
                                MAV_PARAM_TYPE_REAL32)
        await asyncio.to_thread(set_param, op, autopilot, "GF_ACTION", 3, MAV_PARAM_TYPE_INT32)
        result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log")
        # as real PX4 1.16 does: Hold for COM_FAIL_ACT_T (5 s) first, then its own Return
        rtl = await asyncio.to_thread(
            op.wait, "HEARTBEAT", lambda m: m.get_srcComponent() == 1
            and decode_mode(autopilot, m.custom_mode) is FlightMode.RETURN, 20.0)
    finally:
        op.close()
    assert rtl.base_mode & 128
    # the product yielded at the Hold and never commanded again: the Return is PX4's own
    assert result.reason is ExitReason.OPERATOR_TAKEOVER, result.detail
    assert result.takeover.mode_name == "AUTO.LOITER"
    hb_t, ours_after, last_sp = after_takeover(autopilot, tmp_path / "log" / TLOG_NAME,
                                               FlightMode.HOLD)
    assert not [m for m in ours_after if m.get_type() in ("COMMAND_LONG", "SET_ATTITUDE_TARGET")]
    assert last_sp - hb_t <= REACTION_BOUND_S
    mock.stop()   # the mock writes its events as it exits
    assert any("geofence breach at height" in e for e in mock.events())


async def test_that_ardupilots_battery_failsafe_is_yielded_to_and_named(mock_factory, tmp_path):
    autopilot = AutopilotKind.ARDUPILOT
    mock_side, op_url = operator_link(autopilot)
    mock = mock_factory(autopilot, extra=["--connect", mock_side])
    op = await asyncio.to_thread(operator, op_url)
    try:
        await asyncio.to_thread(set_param, op, autopilot, "BATT_FS_LOW_ACT", 2, 2)  # RTL, INT8
        await asyncio.to_thread(set_param, op, autopilot, "BATT_LOW_TIMER", 1, MAV_PARAM_TYPE_INT32)

        def sag() -> None:   # the battery sags below BATT_LOW_VOLT (10.5 V) in flight
            set_param(op, autopilot, "SIM_BATT_VOLTAGE", 10.0, MAV_PARAM_TYPE_REAL32)
        result, (_, mode_at_end) = await fly(
            mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log",
            during=lambda link: take_over_when(link, in_the_circle, sag))
    finally:
        op.close()
    assert result.reason is ExitReason.OPERATOR_TAKEOVER, result.detail
    assert result.takeover.mode_name == "RTL" and mode_at_end is FlightMode.RETURN
    assert "Battery Failsafe" in result.detail   # the autopilot's own words name the cause
    _, meta = read_flight_log(tmp_path / "log")
    texts = [t["text"] for t in meta["takeover"]["statustexts"]]
    assert any(t.startswith("Battery 1 is low") for t in texts)


@pytest.mark.parametrize("autopilot", [AutopilotKind.PX4, AutopilotKind.ARDUPILOT],
                         ids=lambda a: a.value)
def test_that_fly_refuses_a_vehicle_someone_has_armed(mock_factory, tmp_path, autopilot):
    mock_side, op_url = operator_link(autopilot)
    mock = mock_factory(autopilot, extra=["--connect", mock_side, "--ready-after", "0"])
    op = operator(op_url)
    try:
        if autopilot is AutopilotKind.PX4:   # no auto-disarm while the pilot "flies" it
            set_param(op, autopilot, "COM_DISARM_PRFLT", -1.0, MAV_PARAM_TYPE_REAL32)
        else:
            set_param(op, autopilot, "DISARM_DELAY", 0, 2)
        assert op.ack(DO_SET_MODE, *mode_params(autopilot, FlightMode.HOLD)) == 0
        assert op.ack(ARM_DISARM, 1.0) == 0
        proc = subprocess.run(
            [sys.executable, "-m", "asmc_offboard", "fly", "hover", "--connect", mock.url,
             "--log", str(tmp_path / "log"), "--quiet", "--set-guid-options"],
            cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, proc.stdout + proc.stderr
        assert "already armed" in proc.stderr and "--take-over-armed" in proc.stderr
        assert "Traceback" not in proc.stderr
        hb = op.wait("HEARTBEAT", lambda m: m.get_srcComponent() == 1)
        assert hb.base_mode & 128 and decode_mode(autopilot, hb.custom_mode) is FlightMode.HOLD
    finally:
        op.close()
    # nothing was asked of the vehicle: no mode, no arm, no setpoint in the product's tlog
    from pymavlink import mavutil
    conn = mavutil.mavlink_connection(str(tmp_path / "log" / TLOG_NAME))
    ours = []
    while (m := conn.recv_match()) is not None:
        if m.get_type() != "BAD_DATA" and m.get_srcComponent() == COMPANION_COMPONENT_ID:
            ours.append(m)
    assert not [m for m in ours if m.get_type() == "SET_ATTITUDE_TARGET"
                or (m.get_type() == "COMMAND_LONG" and m.command in (DO_SET_MODE, ARM_DISARM))]
