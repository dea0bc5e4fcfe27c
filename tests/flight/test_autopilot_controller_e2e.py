"""`fly --controller autopilot` end to end: the mission's reference streamed as
SET_POSITION_TARGET_LOCAL_NED to the mock vehicle in its own process (tests/e2e_flight.py) over
the real links, the autopilot's own position cascade flying it (docs/flying.md, docs/mock.md).

From the product's tlog: only position targets, with the documented frame and mask, and on
ArduPilot the GUIDED takeoff before them; from flight.csv: the tracking error and the motor
outputs; an operator's mode change still ends the flight as a takeover; MAVSDK flies it on PX4
and is refused, before anything is asked, on ArduPilot.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys

import numpy as np
import pytest
from conftest_mock import Client
from e2e_flight import AUTOPILOTS, CIRCLE, CONTROLLER, OFFBOARD, ROOT, VEHICLE, fly
from flight_metrics import steady_rmse
from pymavlink import mavutil

from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.flight.autopilot_pilot import AUTOPILOT_CONTROLLER
from asmc_offboard.flight.log import SEGMENT_KIND_CODES, TLOG_NAME, read_flight_log
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import COMPANION_COMPONENT_ID, Link
from asmc_offboard.link.loopback import loopback_urls
from asmc_offboard.link.modes import AutopilotKind, FlightMode, decode_mode, encode_mode
from asmc_offboard.mission import SegmentKind, compile_mission

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(180)]

# Steady-state RMSE of CIRCLE flown by the autopilot's own cascade on the realistic mock at
# speed-up 3 (2026-12-25): PX4 0.3901-0.3961 m over 3 flights (mc_pos_control's default gains
# against the realism model's velocity-estimate error: the pid baseline, the same gains, flies
# 0.39 m there too; 0.010 m on the ideal mock), ArduPilot 0.0562-0.1014 m over 3 (AC_PosControl's
# PSC_* defaults). Bounds: 1.5x the largest.
RMSE_BOUND_M = {AutopilotKind.PX4: 1.5 * 0.40, AutopilotKind.ARDUPILOT: 1.5 * 0.1014}
NAV_TAKEOFF, DO_SET_MODE = 22, 176


def operator_link(autopilot: AutopilotKind) -> tuple[str, str]:
    """(the mock's --connect for a second link, the operator's URL): PX4's GCS port (udp),
    ArduPilot's SERIAL1 (tcp), as in test_takeover_e2e.py."""
    return loopback_urls("udp" if autopilot is AutopilotKind.PX4 else "tcp")


def operator(url: str) -> Client:
    c = Client(url)
    c.hello()
    return c


async def take_over_when(link, condition, action) -> None:
    """Once the product's own telemetry satisfies ``condition``, the operator acts (in a thread,
    as a ground station would)."""
    while (tel := link.latest_telemetry()) is None or not condition(tel):
        await asyncio.sleep(0.02)
    await asyncio.to_thread(action)


def in_the_circle(tel) -> bool:
    return tel.armed and tel.pos_enu_m[2] > 1.05   # climbing the rising circle
TRAJ = SEGMENT_KIND_CODES[SegmentKind.TRAJECTORY]


def all_messages(tlog, since=None):
    """(source component, type, message) of everything in the tlog, from ``since`` on."""
    conn = mavutil.mavlink_connection(str(tlog))
    out, started = [], since is None
    while (m := conn.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            continue
        started = started or m._timestamp >= since._timestamp and m.get_type() == since.get_type()
        if started:
            out.append((m.get_srcComponent(), m.get_type(), m))
    return out


def our_messages(tlog):
    """(type, message) of what the product sent, in order."""
    conn = mavutil.mavlink_connection(str(tlog))
    out = []
    while (m := conn.recv_match()) is not None:
        if m.get_type() != "BAD_DATA" and m.get_srcComponent() == COMPANION_COMPONENT_ID:
            out.append((m.get_type(), m))
    return out


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
async def test_that_the_autopilots_own_controller_flies_the_mission_reference(
        mock_factory, tmp_path, autopilot):
    mock = mock_factory(autopilot)
    result, (tel, _) = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log",
                                 kind=AUTOPILOT_CONTROLLER)
    assert result.reason is ExitReason.FINISHED, result.detail
    assert result.handback_mode is FlightMode.LAND and result.handback_ok
    data, meta = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"\n{autopilot.value} --controller autopilot: steady-state RMSE {rmse:.4f} m")
    assert rmse <= RMSE_BOUND_M[autopilot]
    assert meta["controller"] == "autopilot" and meta["setpoint"] == "SET_POSITION_TARGET_LOCAL_NED"
    # not commanded by us: NaN; the reference, the estimate and the error as for the others
    assert np.isnan(data["thrust_norm"]).all() and np.isnan(data["roll_cmd_rad"]).all()
    assert np.isfinite(data["ref_x_m"]).all() and np.isfinite(data["err_z_m"]).all()
    sent = our_messages(tmp_path / "log" / TLOG_NAME)
    targets = [m for t, m in sent if t == "SET_POSITION_TARGET_LOCAL_NED"]
    assert [t for t, _ in sent if t == "SET_ATTITUDE_TARGET"] == []
    assert len(targets) >= result.cycles * 0.9
    assert {(m.coordinate_frame, m.type_mask) for m in targets} == {(1, 2048)}
    # the reference in NED relative to the origin: the highest target is the circle's top
    top = max(-m.z for m in targets)
    assert top == pytest.approx(float(np.max(data["ref_z_m"])), abs=0.02)
    takeoffs = [i for i, (t, m) in enumerate(sent)
                if t == "COMMAND_LONG" and m.command == NAV_TAKEOFF]
    if autopilot is AutopilotKind.ARDUPILOT:
        # GUIDED ignores position targets on the ground: takeoff first, targets once airborne
        assert len(takeoffs) == 1 and sent[takeoffs[0]][1].param7 == pytest.approx(1.0)
        origin_z = float(data["ref_z_m"][0])  # where it armed (the estimate's), + ref(0) = 0
        # ...and the first target after it only once the copter had left the ground: it said
        # so (EXTENDED_SYS_STATE no longer ON_GROUND: ArduPilot's land_complete cleared) or it
        # was 0.25 m above where it armed (LOCAL_POSITION_NED)
        said = None
        for src, t, m in all_messages(tmp_path / "log" / TLOG_NAME, since=sent[takeoffs[0]][1]):
            if src == COMPANION_COMPONENT_ID and t == "SET_POSITION_TARGET_LOCAL_NED":
                assert said is not None, "a position target before the copter left the ground"
                break
            if src != COMPANION_COMPONENT_ID and (
                    (t == "EXTENDED_SYS_STATE" and m.landed_state != 1)
                    or (t == "LOCAL_POSITION_NED" and -m.z - origin_z >= 0.24)):
                said = said or m
        else:
            pytest.fail("no position target after the takeoff")
    else:
        assert takeoffs == []  # PX4's OFFBOARD position control leaves the ground by itself
    # motor outputs (SERVO_OUTPUT_RAW) around the hover thrust while flying the circle
    traj = data["segment_kind"] == TRAJ
    motors = data["motor_out_mean"][traj]
    assert np.isfinite(motors).all()
    hover = {AutopilotKind.PX4: 0.49, AutopilotKind.ARDUPILOT: 0.37}[autopilot]
    assert float(np.mean(motors)) == pytest.approx(hover, abs=0.03)


@pytest.mark.parametrize("autopilot", AUTOPILOTS, ids=lambda a: a.value)
async def test_that_an_operators_mode_ends_an_autopilot_controller_flight_as_a_takeover(
        mock_factory, tmp_path, autopilot):
    mock_side, op_url = operator_link(autopilot)
    mock = mock_factory(autopilot, extra=["--connect", mock_side])
    op = await asyncio.to_thread(operator, op_url)
    try:
        def switch() -> None:
            cmd = encode_mode(autopilot, FlightMode.HOLD)
            assert op.ack(DO_SET_MODE, cmd.param1_base_mode, cmd.param2_custom_mode,
                          cmd.param3_custom_sub_mode) == 0
        result, (_, mode_at_end) = await fly(
            mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log", kind=AUTOPILOT_CONTROLLER,
            during=lambda link: take_over_when(link, in_the_circle, switch))
    finally:
        op.close()
    assert result.reason is ExitReason.OPERATOR_TAKEOVER, result.detail
    assert result.takeover.mode is FlightMode.HOLD and result.handback_mode is None
    assert mode_at_end is FlightMode.HOLD
    # after the HEARTBEAT that showed the operator's mode: no target, no command from us
    conn = mavutil.mavlink_connection(str(tmp_path / "log" / TLOG_NAME))
    seen_hold, after = False, []
    while (m := conn.recv_match()) is not None:
        if m.get_type() == "BAD_DATA":
            continue
        if m.get_srcComponent() == COMPANION_COMPONENT_ID:
            if seen_hold and m.get_type() != "HEARTBEAT":
                after.append(m.get_type())
        elif (m.get_type() == "HEARTBEAT" and m.base_mode & 128
              and decode_mode(autopilot, m.custom_mode) is FlightMode.HOLD):
            seen_hold = True
    assert seen_hold and after == []
    _, meta = read_flight_log(tmp_path / "log")
    assert meta["exit_reason"] == "operator_takeover" and meta["controller"] == "autopilot"


async def test_that_every_controller_logs_the_motor_outputs(mock_factory, tmp_path):
    mock = mock_factory(AutopilotKind.PX4, ideal=True)
    result, _ = await fly(mock, CIRCLE, CommandLevel.ATTITUDE, tmp_path / "log",
                          kind=ControllerKind.ASMC)
    assert result.reason is ExitReason.FINISHED, result.detail
    data, meta = read_flight_log(tmp_path / "log")
    assert meta["controller"] == "asmc"
    motors = data["motor_out_mean"][data["segment_kind"] == TRAJ]
    assert np.isfinite(motors).all()
    # the ideal PX4 mock's motors: hover at MPC_THR_HOVER 0.5; the circle tilts a little more
    assert 0.47 <= float(np.min(motors)) and float(np.max(motors)) <= 0.56


@pytest.fixture
def mavsdk_url():
    pytest.importorskip("mavsdk", reason="the MAVSDK backend is an optional extra")

    def url(mock):   # pymavlink-style mock URL -> MAVSDK's
        scheme, rest = mock.url.split(":", 1)
        return "mavsdk+" + ("udpin://" if scheme == "udpin" else "tcpout://") + rest
    return url


async def test_that_mavsdk_flies_position_targets_on_px4(mock_factory, tmp_path, mavsdk_url):
    mock = mock_factory(AutopilotKind.PX4)
    mission = compile_mission(CIRCLE, CIRCLE["name"])
    link = await Link.connect(mavsdk_url(mock), timeout_s=60.0,
                              stall_timeout_s=OFFBOARD.mavsdk_stall_timeout_s)
    try:
        assert link.position_target_refusal() is None
        result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                      tmp_path / "log", handle_signals=False,
                                      kind=AUTOPILOT_CONTROLLER, controller=CONTROLLER,
                                      vehicle=VEHICLE)
    finally:
        await link.close()
    assert result.reason is ExitReason.FINISHED, result.detail
    data, _ = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"\npx4 --controller autopilot over MAVSDK: steady-state RMSE {rmse:.4f} m")
    assert rmse <= RMSE_BOUND_M[AutopilotKind.PX4]


def test_that_fly_refuses_mavsdk_position_targets_to_ardupilot_in_one_line(
        mock_factory, tmp_path, mavsdk_url):
    mock = mock_factory(AutopilotKind.ARDUPILOT)
    proc = subprocess.run(
        [sys.executable, "-m", "asmc_offboard", "fly", "hover", "--controller", "autopilot",
         "--connect", mavsdk_url(mock), "--quiet", "--log", str(tmp_path / "log")],
        capture_output=True, text=True, timeout=150, check=False, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("asmc-offboard: error:")]
    assert len(errors) == 1
    assert "not supported through MAVSDK against ArduPilot" in errors[0]
    assert "armed" not in proc.stderr and "GUIDED requested" not in proc.stderr
    mock.stop()
    assert not any("armed" in e for e in mock.events())  # nothing was asked of the vehicle
