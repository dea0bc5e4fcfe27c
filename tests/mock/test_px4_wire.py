"""PX4 personality over real UDP (mock in its own process, pymavlink client): parameters,
commands, own flight modes, offboard entry refusal and the offboard-loss failsafe timing."""

from __future__ import annotations

import struct
import time

import pytest
from conftest_mock import Client, free_port, mock_process, px4_mode, quat_from_euler_ned
from pymavlink.dialects.v20 import ardupilotmega as ml

from sitl_mock.px4 import PX4_PARAMS

pytestmark = pytest.mark.e2e

HOME_ALT_M = 488.0


def _bytewise_int(v: int) -> float:
    return struct.unpack("<f", struct.pack("<i", v))[0]


def _int_of(field: float) -> int:
    return struct.unpack("<i", struct.pack("<f", field))[0]


@pytest.fixture(scope="module")
def px4():
    port = free_port()
    # PX4's protocol, not tracking: the ideal vehicle (docs/mock.md; its realism: test_realism.py)
    with mock_process(["--autopilot", "px4", "--ideal", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", "8", "--ready-after", "1"]) as mp:
        client = Client(f"udpin:127.0.0.1:{port}")
        try:
            client.hello()
            client.trim_px4_streams()
            client.wait_sim(1.2)
            yield client, mp
        finally:
            client.close()


def test_that_px4_params_list_read_set_and_send_integers_bytewise(px4):
    c, _ = px4
    c.mav.param_request_list_send(1, 1)
    seen = {}
    n = len(PX4_PARAMS)  # 17 since MPC_Z_V_AUTO_DN / MPC_LAND_ALT1 / MPC_LAND_ALT2 (2026-12-15)
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and len(seen) < n:
        m = c.recv(0.1)
        if m is not None and m.get_type() == "PARAM_VALUE":
            seen[m.param_index] = m
    assert sorted(seen) == list(range(n))
    assert {m.param_count for m in seen.values()} == {n}
    names = {m.param_id for m in seen.values()}
    assert {"MPC_THR_HOVER", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "COM_DISARM_PRFLT"} <= names

    sysid = c.param_read("MAV_SYS_ID")
    assert sysid.param_type == ml.MAV_PARAM_TYPE_INT32
    assert sysid.param_value == pytest.approx(1.4e-45, rel=0.01)  # the int 1, byte-wise
    assert _int_of(sysid.param_value) == 1

    reply = c.param_set("COM_OBL_RC_ACT", _bytewise_int(4), ml.MAV_PARAM_TYPE_INT32)
    assert _int_of(reply.param_value) == 4
    reply = c.param_set("COM_OBL_RC_ACT", _bytewise_int(9), ml.MAV_PARAM_TYPE_INT32)
    assert _int_of(reply.param_value) == 4  # out of [0, 7]: refused, old value echoed
    reply = c.param_set("COM_OBL_RC_ACT", 0.0, ml.MAV_PARAM_TYPE_REAL32)
    assert _int_of(reply.param_value) == 4  # wrong param_type: refused
    assert c.param_set("COM_OBL_RC_ACT", _bytewise_int(0), 6).param_value == 0.0

    c.mav.param_request_read_send(1, 1, b"", 0)
    by_index = c.wait("PARAM_VALUE", lambda m: m.param_index == 0)
    assert by_index.param_id == "MPC_THR_HOVER"
    assert by_index.param_value == pytest.approx(0.5)
    assert c.param_set("MPC_THR_HOVER", 0.45, 9).param_value == pytest.approx(0.45)
    assert c.param_set("MPC_THR_HOVER", 0.95, 9).param_value == pytest.approx(0.45)
    assert c.param_set("MPC_THR_HOVER", 0.5, 9).param_value == pytest.approx(0.5)

    c.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    assert not [m for m in c.drain(0.4) if m.get_type() == "PARAM_VALUE"]


def test_that_px4_answers_generic_commands_and_honours_message_intervals(px4):
    c, _ = px4
    acks = c.command(ml.MAV_CMD_REQUEST_MESSAGE, ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert acks[0].result == ml.MAV_RESULT_ACCEPTED
    assert (acks[0].target_system, acks[0].target_component) == (245, 190)
    ver = c.wait("AUTOPILOT_VERSION")
    assert ver.capabilities & ml.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert ver.capabilities & ml.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert ver.flight_sw_version >> 16 == (1 << 8) | 16  # 1.16
    assert c.ack(ml.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == ml.MAV_RESULT_ACCEPTED
    c.wait("AUTOPILOT_VERSION")
    assert c.ack(ml.MAV_CMD_GET_HOME_POSITION) == ml.MAV_RESULT_ACCEPTED
    home = c.wait("HOME_POSITION")
    assert home.altitude == int(HOME_ALT_M * 1000)

    assert c.set_rate(ml.MAVLINK_MSG_ID_HIGHRES_IMU, 20.0) == ml.MAV_RESULT_ACCEPTED
    imu = [c.wait("HIGHRES_IMU") for _ in range(6)]
    gaps_s = [(b.time_usec - a.time_usec) * 1e-6 for a, b in zip(imu, imu[1:])]
    assert gaps_s == pytest.approx([0.05] * 5, abs=0.0025)  # sim-time spacing, at speedup 8
    assert imu[-1].zacc == pytest.approx(-9.81, abs=0.05)  # at rest: specific force up (FRD)
    c.command(ml.MAV_CMD_GET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_HIGHRES_IMU)
    assert c.wait("MESSAGE_INTERVAL").interval_us == 50_000
    assert c.ack(ml.MAV_CMD_SET_MESSAGE_INTERVAL, ml.MAVLINK_MSG_ID_HIGHRES_IMU, -1) == 0
    c.drain(0.1)
    assert not [m for m in c.drain(0.3) if m.get_type() == "HIGHRES_IMU"]
    assert c.ack(ml.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 1e5) == ml.MAV_RESULT_DENIED

    assert c.ack(ml.MAV_CMD_DO_SET_SERVO, 1, 1500) == ml.MAV_RESULT_UNSUPPORTED
    c.mav.command_long_send(7, 1, ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert not [m for m in c.drain(0.4) if m.get_type() == "COMMAND_ACK"]  # not for us
    counters = c.banner_counters()
    assert counters["tgt"] >= 1
    assert counters["ok"] > 10


def test_that_px4_takes_off_holds_returns_lands_and_disarms_by_itself(px4):
    c, _ = px4
    assert c.param_set("RTL_RETURN_ALT", 4.0, 9).param_value == pytest.approx(4.0)
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    assert c.ack(ml.MAV_CMD_NAV_TAKEOFF, *[float("nan")] * 6, HOME_ALT_M + 3.0) == 0
    c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(4, 2))  # AUTO.TAKEOFF
    c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(4, 3), timeout_s=6)  # AUTO.LOITER
    pos = c.wait("LOCAL_POSITION_NED")
    assert pos.z == pytest.approx(-3.0, abs=0.3)
    assert c.wait("EXTENDED_SYS_STATE").landed_state == ml.MAV_LANDED_STATE_IN_AIR
    gpos = c.wait("GLOBAL_POSITION_INT")
    assert gpos.relative_alt == pytest.approx(3000, abs=300)
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0) == ml.MAV_RESULT_TEMPORARILY_REJECTED

    assert c.ack(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH) == ml.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(4, 5))
    top = c.wait("LOCAL_POSITION_NED", lambda m: m.z < -3.9, timeout_s=5)
    assert top.z == pytest.approx(-4.0, abs=0.2)
    c.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == ml.MAV_LANDED_STATE_ON_GROUND,
           timeout_s=10)
    disarmed = c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED,
                      timeout_s=5)
    assert disarmed.custom_mode == px4_mode(4, 5)
    texts = c.statustexts + [m.text for m in c.drain(0.3) if m.get_type() == "STATUSTEXT"]
    assert any("Landing detected" in t for t in texts), texts

    # COM_DISARM_PRFLT: armed but never taking off -> disarmed by itself
    assert c.ack(ml.MAV_CMD_DO_SET_MODE, 1, 3, 0) == ml.MAV_RESULT_ACCEPTED
    assert c.param_set("COM_DISARM_PRFLT", 1.5, 9).param_value == pytest.approx(1.5)
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
    t_armed = c.sim_time_s()
    c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s=5)
    assert c.last_boot_ms / 1000.0 - t_armed == pytest.approx(1.5, abs=0.15)


def test_that_px4_refuses_offboard_arming_until_streamed_and_fails_safe_after_loss_timeout():
    port = free_port()
    # PX4's protocol, not tracking: the ideal vehicle (docs/mock.md; its realism: test_realism.py)
    with mock_process(["--autopilot", "px4", "--ideal", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", "2", "--ready-after", "0.5"]) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            c.hello()
            c.wait_sim(0.6)
            loss_t = 0.5  # non-default, to show the parameter is what counts
            assert c.param_set("COM_OF_LOSS_T", loss_t, 9).param_value == pytest.approx(loss_t)
            assert c.param_set("COM_OBL_RC_ACT", _bytewise_int(4), 6).param_value != 0.0

            # OFFBOARD accepted while disarmed with no stream, acknowledged twice
            acks = c.command(ml.MAV_CMD_DO_SET_MODE, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0,
                             collect_s=0.3)
            assert [a.result for a in acks] == [ml.MAV_RESULT_ACCEPTED] * 2
            c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(6))
            assert c.ack(400, 1) == ml.MAV_RESULT_TEMPORARILY_REJECTED

            q = quat_from_euler_ned(0.0, 0.0, 0.0)
            t_start = c.sim_time_s()
            results = []
            armed_at = None
            last_send_sim = t_start
            last_try = -1.0
            while c.last_boot_ms / 1000.0 - t_start < 1.6:
                c.attitude_target(q, 0.0 if armed_at is None else 0.6, type_mask=7)
                last_send_sim = c.last_boot_ms / 1000.0
                c.drain(0.02)
                elapsed = c.last_boot_ms / 1000.0 - t_start
                if armed_at is None and elapsed > 0.3 and elapsed - last_try >= 0.1:
                    last_try = elapsed
                    c.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                    ack = c.wait("COMMAND_ACK", lambda m: m.command == 400)
                    # the mock's time as it answered: what came before the ack is read by now
                    # (`elapsed`, read before the command, lags with a client that lags)
                    answered = c.last_boot_ms / 1000.0 - t_start
                    results.append((round(answered, 2), ack.result))
                    if ack.result == ml.MAV_RESULT_ACCEPTED:
                        armed_at = answered
            assert results[0][1] == ml.MAV_RESULT_TEMPORARILY_REJECTED
            assert armed_at is not None, results
            # about 1 s of streaming, as PX4 did. t_start is the client's view as it began to
            # stream: a client lagging then makes armed_at longer, never shorter (upper bound:
            # 0.1 s between tries plus 0.2 s of client lag at speed-up 2)
            assert 0.98 <= armed_at <= 1.5, results
            climb = c.wait("LOCAL_POSITION_NED", lambda m: m.z < -0.3, timeout_s=5)
            assert climb.vz < 0.0

            # stop streaming: failsafe into COM_OBL_RC_ACT = 4 (AUTO.LAND) after COM_OF_LOSS_T
            t_last_sp_client = last_send_sim
            hb = c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(4, 6), timeout_s=5)
            assert hb.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED
            t_seen = c.sim_time_s()
            text = next(t for t in c.statustexts + [c.wait("STATUSTEXT").text]
                        if t.startswith("Offboard lost"))
            sp_ms, fs_ms = int(text.split()[3]), int(text.split()[6])
            print(f"offboard arming accepted after {armed_at:.2f} s of streaming; failsafe "
                  f"{(fs_ms - sp_ms) / 1000.0:.3f} s after the last setpoint (mock clock), "
                  f"{t_seen - t_last_sp_client:.3f} s (client view), COM_OF_LOSS_T {loss_t}")
            assert (fs_ms - sp_ms) / 1000.0 == pytest.approx(loss_t, abs=0.01)
            # the client's own view (its last send vs. the first telemetry after the switch):
            # never sooner than COM_OF_LOSS_T; later by what the client lagged as it last sent
            # (its clock is the newest sample it had read), times the speed-up 2
            assert loss_t - 0.02 <= t_seen - t_last_sp_client <= loss_t + 0.3
            c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED,
                   timeout_s=10)
        finally:
            c.close()
        summary = mp.stop()
    assert summary["dropped_total"] == 0
    assert summary["sim_time_s"] > 3.0


def test_that_px4_takes_command_int_set_mode_messages_and_a_forced_disarm_in_flight(px4):
    c, _ = px4
    c.mav.command_int_send(1, 1, 0, ml.MAV_CMD_REQUEST_MESSAGE, 0, 0,
                           ml.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    assert c.wait("COMMAND_ACK", lambda m: m.command == ml.MAV_CMD_REQUEST_MESSAGE).result == 0
    c.wait("AUTOPILOT_VERSION")
    c.mav.set_mode_send(1, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4_mode(2))  # ALTCTL
    assert c.wait("COMMAND_ACK", lambda m: m.command == ml.MAVLINK_MSG_ID_SET_MODE).result == 0
    c.wait("HEARTBEAT", lambda m: m.custom_mode == px4_mode(2))
    assert c.ack(ml.MAV_CMD_DO_SET_MODE, 1, 9, 0) == ml.MAV_RESULT_DENIED  # no such main mode
    assert c.ack(ml.MAV_CMD_DO_SET_MODE, 1, 4, 4) == ml.MAV_RESULT_DENIED  # no mission

    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
    c.mav.command_int_send(1, 1, ml.MAV_FRAME_GLOBAL, ml.MAV_CMD_NAV_TAKEOFF, 0, 0,
                           float("nan"), 0, 0, float("nan"), 0, 0, HOME_ALT_M + 2.0)
    assert c.wait("COMMAND_ACK", lambda m: m.command == ml.MAV_CMD_NAV_TAKEOFF).result == 0
    c.wait("LOCAL_POSITION_NED", lambda m: m.z < -1.8, timeout_s=5)
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0) == ml.MAV_RESULT_TEMPORARILY_REJECTED
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == ml.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED)
    falling = c.wait("LOCAL_POSITION_NED", lambda m: m.vz > 2.0, timeout_s=3)  # motors off
    assert falling.z < 0.0
    c.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == ml.MAV_LANDED_STATE_ON_GROUND,
           timeout_s=3)
    assert c.ack(ml.MAV_CMD_DO_FLIGHTTERMINATION, 1) == ml.MAV_RESULT_ACCEPTED


def test_that_px4_streams_altitude_and_highres_imu_unasked_at_the_real_rates():
    # real PX4 v1.16 SIH on its onboard link, nothing asked: ALTITUDE 9.7 /s, HIGHRES_IMU 48 /s
    # (tests/fixtures/px4-1.16-offboard-loss-land.tlog, first 20 s); rates below on sim time
    port = free_port()
    with mock_process(["--autopilot", "px4", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", "1"]) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            c.hello()
            msgs = c.drain(2.0)
        finally:
            c.close()
        mp.stop()
    stamps = {"ALTITUDE": [], "HIGHRES_IMU": []}
    for m in msgs:
        if m.get_type() in stamps:
            stamps[m.get_type()].append(m.time_usec * 1e-6)
    for typ, real_hz in (("ALTITUDE", 9.7), ("HIGHRES_IMU", 48.25)):
        t = stamps[typ]
        assert len(t) >= 5, typ
        assert (len(t) - 1) / (t[-1] - t[0]) == pytest.approx(real_hz, rel=0.1), typ
