"""Unit tests of the mock's pieces without a running vehicle: parameter encoding, stream
scheduling, the link layer's drop counters, the personalities' rules, options and CLI errors."""

from __future__ import annotations

import math
import socket
import struct
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.config import load_vehicle
from asmc_offboard.sim.vehicle_sim import VehicleSim
from sitl_mock import cli
from sitl_mock.ardupilot import CopterAutopilot, CopterMode
from sitl_mock.autopilot import Nav
from sitl_mock.options import MockOptions
from sitl_mock.params import (
    MAV_PARAM_TYPE_INT8,
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    MAV_PARAM_TYPE_UINT16,
    ParamEncoding,
    decode_wire,
    encode_wire,
    int_range,
    is_signalling_nan_pattern,
)
from sitl_mock.protocol import VehicleLink
from sitl_mock.px4 import OFFBOARD_STREAM_MIN_S, Px4Autopilot
from sitl_mock.streams import StreamScheduler
from sitl_mock.telemetry import SUPPORTED, Home

# --- parameters -------------------------------------------------------------------------------


def test_that_px4_sends_integer_one_as_the_float_with_the_same_bytes():
    field = encode_wire(1, MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE)
    assert field == pytest.approx(1.4e-45, rel=0.01)
    assert struct.pack("<f", field) == struct.pack("<i", 1)
    assert encode_wire(8, MAV_PARAM_TYPE_INT32, ParamEncoding.C_CAST) == 8.0


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([MAV_PARAM_TYPE_INT8, MAV_PARAM_TYPE_UINT16, MAV_PARAM_TYPE_INT32]),
       st.sampled_from(list(ParamEncoding)), st.data())
def test_that_integer_params_round_trip_through_the_wire_field(ptype, enc, data):
    lo, hi = int_range(ptype)
    if enc is ParamEncoding.C_CAST:
        lo, hi = max(lo, -(2**24)), min(hi, 2**24)  # exact in a float32
    v = data.draw(st.integers(lo, hi))
    raw = struct.pack({2: "<b", 3: "<H", 6: "<i"}[ptype], v).ljust(4, b"\0")
    if enc is ParamEncoding.BYTEWISE and is_signalling_nan_pattern(raw):
        with pytest.raises(ValueError, match="signalling-NaN"):
            encode_wire(v, ptype, enc)
        return
    assert decode_wire(encode_wire(v, ptype, enc), ptype, enc) == v


def test_that_a_signalling_nan_integer_is_refused_not_corrupted():
    with pytest.raises(ValueError, match="signalling-NaN"):
        encode_wire(-4194305, MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE)
    assert decode_wire(encode_wire(-1, MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE),
                       MAV_PARAM_TYPE_INT32, ParamEncoding.BYTEWISE) == -1


def test_that_bad_wire_values_are_refused():
    with pytest.raises(ValueError, match="not an integer"):
        decode_wire(2.5, MAV_PARAM_TYPE_INT32, ParamEncoding.C_CAST)
    with pytest.raises(ValueError, match="non-finite"):
        decode_wire(float("nan"), MAV_PARAM_TYPE_REAL32, ParamEncoding.BYTEWISE)
    with pytest.raises(ValueError, match="padding"):  # 0x00010000 is not an int8
        decode_wire(struct.unpack("<f", struct.pack("<i", 65536))[0], MAV_PARAM_TYPE_INT8,
                    ParamEncoding.BYTEWISE)
    table = Px4Autopilot.make_params()
    with pytest.raises(ValueError, match=r"COM_OBL_RC_ACT: 9.0 outside \[0, 7\]"):
        table.set("COM_OBL_RC_ACT", 9)
    with pytest.raises(KeyError, match="NOPE"):
        table.get("NOPE")
    with pytest.raises(ValueError, match="param_type 9"):
        table.set_from_wire("COM_OBL_RC_ACT", 1.0, 9)


# --- streams ----------------------------------------------------------------------------------


def test_that_streams_fire_on_sim_time_and_follow_set_message_interval():
    s = StreamScheduler({ml.MAVLINK_MSG_ID_ATTITUDE: 50.0}, SUPPORTED)
    fired = [t for t in np.arange(0.0, 1.0, 0.002) if ml.MAVLINK_MSG_ID_ATTITUDE in s.due(t)]
    assert len(fired) == 50
    assert np.diff(fired) == pytest.approx(0.02, abs=1e-9)
    assert s.set_interval_us(ml.MAVLINK_MSG_ID_ATTITUDE, 100_000, 1.0)
    assert s.interval_s(ml.MAVLINK_MSG_ID_ATTITUDE) == pytest.approx(0.1)
    assert s.set_interval_us(ml.MAVLINK_MSG_ID_ATTITUDE, -1, 1.0)
    assert s.due(5.0) == []
    assert s.set_interval_us(ml.MAVLINK_MSG_ID_ATTITUDE, 0, 5.0)  # back to the default
    assert s.interval_s(ml.MAVLINK_MSG_ID_ATTITUDE) == pytest.approx(0.02)
    assert not s.set_interval_us(4242, 1e5, 5.0)  # a message the mock cannot send


# --- link layer -------------------------------------------------------------------------------


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.e2e   # a real UDP socket
def test_that_the_link_counts_and_drops_garbage_truncation_unknown_ids_and_wrong_targets():
    port = _free_udp_port()
    link = VehicleLink(f"udpin:127.0.0.1:{port}", max_messages_per_poll=5)
    link.open()
    enc = ml.MAVLink(None, srcSystem=245, srcComponent=190)
    arm = ml.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(enc)
    other = ml.MAVLink_command_long_message(9, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(enc)
    unknown = bytes([0xFD, 2, 0, 0, 0, 245, 190, 0x39, 0x30, 0x05, 1, 2, 0xAA, 0xBB])
    bad_crc = bytearray(arm)
    bad_crc[-1] ^= 0xFF
    hb = ml.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(enc)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for pkt in (b"\x00\x01garbage", arm[:20], unknown, bytes(bad_crc), other, arm,
                        *[hb] * 8):
                s.sendto(pkt, ("127.0.0.1", port))
            time.sleep(0.1)
            got = link.poll()
        c = link.counters
        assert [m.msg.get_type() for m in got] == ["COMMAND_LONG"] + ["HEARTBEAT"] * 4
        assert (c.bad_frames, c.truncated_frames, c.unknown_messages) == (2, 1, 1)
        assert (c.wrong_target, c.flood_dropped, c.messages_accepted) == (1, 4, 5)
        assert c.dropped_total() == 9
    finally:
        link.close()


@pytest.mark.e2e   # a real TCP socket
def test_that_a_tcp_client_can_reconnect_after_closing():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    link = VehicleLink(f"tcpin:127.0.0.1:{port}")
    link.open()
    try:
        for _ in range(2):
            client = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=245,
                                                retries=0)
            enc = ml.MAVLink(client, srcSystem=245, srcComponent=190)
            deadline = time.monotonic() + 2.0
            got = []
            while not got and time.monotonic() < deadline:
                enc.heartbeat_send(6, 8, 0, 0, 0, 3)
                time.sleep(0.02)
                got = link.poll()
            assert got and got[0].msg.get_type() == "HEARTBEAT"
            client.close()
            deadline = time.monotonic() + 1.0
            while link.has_peer and time.monotonic() < deadline:
                link.poll()
                time.sleep(0.01)
            assert not link.has_peer
    finally:
        link.close()


# --- personality rules (autopilot objects on a real VehicleSim, no sockets) --------------------


def _autopilot(cls, ready_after_s: float = 0.0, profile=None):
    vehicle = load_vehicle()
    sim = VehicleSim(vehicle, profile=profile)
    return cls(sim, vehicle, cls.make_params(), ready_after_s), sim


def _run(ap, sim, seconds: float, tick: float = 0.002, every=None) -> None:
    for _ in range(int(round(seconds / tick))):
        ap.t_s = sim.t_s
        if every is not None:
            every(ap, sim.t_s)
        ap.check_failsafes(sim.t_s)
        ap.update(sim.t_s, tick)
        sim.advance(tick)


class _AttTarget:
    def __init__(self, q=(1.0, 0.0, 0.0, 0.0), thrust=0.5, type_mask=7, rates=(0.0, 0.0, 0.0)):
        self.q, self.thrust, self.type_mask = list(q), thrust, type_mask
        self.body_roll_rate, self.body_pitch_rate, self.body_yaw_rate = rates
        self.thrust_body = [0.0, 0.0, 0.0]


def test_that_px4_arming_in_offboard_needs_one_second_of_setpoints():
    ap, sim = _autopilot(Px4Autopilot)
    assert ap.set_mode(6, 0) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_TEMPORARILY_REJECTED
    results = []

    def stream(a, t):
        if round(t / 0.002) % 10 == 0:  # 50 Hz
            a.handle_attitude_target(_AttTarget(thrust=0.0), t)
            if round(t / 0.002) % 50 == 0 and not a.armed:
                results.append((round(t, 3), a.arm_request(False)))

    _run(ap, sim, 1.5, every=stream)
    accepted = [t for t, r in results if r == ml.MAV_RESULT_ACCEPTED]
    assert accepted and accepted[0] == pytest.approx(OFFBOARD_STREAM_MIN_S, abs=0.11)
    assert all(r == ml.MAV_RESULT_TEMPORARILY_REJECTED for t, r in results if t < 0.99)


def test_that_px4_offboard_loss_switches_to_the_configured_mode_after_com_of_loss_t():
    ap, sim = _autopilot(Px4Autopilot)
    ap.params.set("COM_OBL_RC_ACT", 5)  # Hold
    ap.params.set("COM_OF_LOSS_T", 0.8)
    last = {}

    def stream(a, t):
        if t < 1.5 and round(t / 0.002) % 10 == 0:
            a.handle_attitude_target(_AttTarget(thrust=0.55), t)
            last["t"] = t
        if t >= 1.2 and not a.armed:
            assert a.set_mode(6, 0) == 0 and a.arm_request(False) == 0

    _run(ap, sim, 3.0, every=stream)
    fs = [e for e in ap.events if "failsafe" in e.text and "->" in e.text]
    assert ap.mode_name() == "AUTO.LOITER" and ap.nav is Nav.POS_HOLD
    assert fs and fs[0].t_s - last["t"] == pytest.approx(0.8, abs=0.0021)


def test_that_copter_ignores_bad_targets_and_reads_thrust_by_guid_options():
    ap, _ = _autopilot(CopterAutopilot)
    assert ap.handle_attitude_target(_AttTarget(), 0.0) == "not_guided"
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    assert ap.handle_attitude_target(_AttTarget(q=(1.01, 0, 0, 0)), 0.0) == "non_unit_quaternion"
    assert ap.handle_attitude_target(_AttTarget(q=(1.0005, 0, 0, 0)), 0.0) == "ok"
    assert ap.handle_attitude_target(_AttTarget(type_mask=3), 0.0) == "partial_rate_bits"
    assert ap.handle_attitude_target(_AttTarget(type_mask=0x47), 0.0) == "throttle_ignored"
    assert ap.guided_reinits == 1 and ap.nav is Nav.POS_HOLD
    assert ap.climb_rate_request_m_s(0.5) == 0.0
    assert ap.climb_rate_request_m_s(0.8) == pytest.approx(1.5)
    assert ap.climb_rate_request_m_s(0.0) == pytest.approx(-1.5)
    assert not ap.thrust_is_thrust()
    ap.params.set("GUID_OPTIONS", 8)
    assert ap.thrust_is_thrust()
    assert ap.thrust_norm_to_n(0.39) == pytest.approx(0.65 * 9.81)


def test_that_copter_needs_a_gps_origin_to_arm_in_guided_but_not_in_guided_nogps():
    # real Copter 4.7 SITL: GUIDED is accepted while disarmed before the EKF origin, the arming
    # check refuses; GUIDED_NOGPS arms; once armed, GUIDED needs the position
    ap, _ = _autopilot(CopterAutopilot, ready_after_s=40.0)
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_FAILED
    assert ap.set_mode(CopterMode.GUIDED_NOGPS) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_ACCEPTED
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_FAILED
    assert ap.set_mode(CopterMode.AUTO) == ml.MAV_RESULT_FAILED


# --- options and CLI --------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, match", [
    ({"speedup": 0.0}, "speedup"),
    ({"scenario": "D"}, "scenario = 'D'; allowed none, A, B, C"),
    ({"connect": ("serial:/dev/ttyS0",)}, "scheme one of"),
    ({"connect": ("udpout:127.0.0.1:99999",)}, "port 99999"),
    ({"tick_s": 0.0025}, "whole physics steps"),
    ({"noise_std": {"wind": 1.0}}, "noise_std"),
])
def test_that_bad_options_name_the_key_and_the_allowed_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MockOptions(**kwargs)


def test_that_the_cli_reports_bad_arguments_and_exits_2(capsys):
    assert cli.main(["--connect", "bogus"]) == 2
    assert "bogus" in capsys.readouterr().err
    assert cli.main(["--home", "91,0,0"]) == 2
    assert "lat in [-90, 90]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["--autopilot", "inav"])
    assert Home.parse("1,2,3").geodetic(0.0, 0.0) == (1.0, 2.0)
    lat, _ = Home.parse("0,0,0").geodetic(1000.0, 0.0)
    assert lat == pytest.approx(math.degrees(1000.0 / 6_378_137.0))


class _PosTarget:
    def __init__(self, x=0.0, y=0.0, z=0.0, type_mask=0b110111111000, frame=1):
        self.coordinate_frame, self.type_mask = frame, type_mask
        self.x, self.y, self.z = x, y, z
        self.vx = self.vy = self.vz = 0.0
        self.yaw = 0.0


def _offboard_flight(make_target, seconds: float):
    """PX4 in OFFBOARD, armed after 1.2 s of a 50 Hz stream of make_target(t)."""
    ap, sim = _autopilot(Px4Autopilot)

    def stream(a, t):
        if round(t / 0.002) % 10 == 0:
            target = make_target(t)
            kind = a.handle_position_target if isinstance(target, _PosTarget) else \
                a.handle_attitude_target
            assert kind(target, t) == "ok"
        if t >= 1.2 and not a.armed:
            assert a.set_mode(6, 0) == 0 and a.arm_request(False) == 0

    _run(ap, sim, seconds, every=stream)
    return ap, sim.state()


def test_that_px4_body_rate_targets_are_flown_in_frd():
    # yaw rate +0.5 rad/s FRD is clockwise from above: ENU yaw decreases; thrust via thrust_body
    def target(t):
        tgt = _AttTarget(type_mask=128 | 32, rates=(0.0, 0.0, 0.5))
        tgt.thrust_body = [0.0, 0.0, -0.52]
        return tgt

    ap, st = _offboard_flight(target, 3.2)
    assert st.body_rates_flu_rad_s[2] == pytest.approx(-0.5, abs=0.05)
    assert st.pos_enu_m[2] > 0.1  # 0.52 > hover 0.5: it climbs
    assert ap.setpoint.thrust_norm == pytest.approx(0.52)


def test_that_px4_position_targets_in_ned_move_the_vehicle_in_enu():
    ap, st = _offboard_flight(lambda t: _PosTarget(x=1.0, y=0.0, z=-1.5), 12.0)
    assert st.pos_enu_m == pytest.approx([0.0, 1.0, 1.5], abs=0.15)  # north -> ENU y
    assert ap.handle_position_target(_PosTarget(frame=8), 12.0) == "unusable_position_target"


def test_that_copter_rtl_climbs_to_rtl_alt_flies_home_lands_and_disarms_two_seconds_later():
    ap, sim = _autopilot(CopterAutopilot)
    ap.params.set("RTL_ALT", 500)
    ap.params.set("LAND_SPEED", 150)
    assert ap.set_mode(CopterMode.GUIDED) == 0 and ap.arm_request(False) == 0
    assert ap.handle_command(ml.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 3.0), 584.0) == [0]
    _run(ap, sim, 4.0)
    pos = _PosTarget(x=4.0, y=-3.0, z=-3.0)  # NED: 4 m north, 3 m west
    for _ in range(3):
        assert ap.handle_position_target(pos, sim.t_s) == "ok"
        _run(ap, sim, 2.5)
    assert sim.state().pos_enu_m == pytest.approx([-3.0, 4.0, 3.0], abs=0.3)
    assert ap.handle_command(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0,) * 7, 584.0) == [0]
    z_max, touchdown = 0.0, None
    for _ in range(200):
        _run(ap, sim, 0.1)
        st = sim.state()
        z_max = max(z_max, st.pos_enu_m[2])
        if touchdown is None and st.on_ground:
            touchdown = sim.t_s
            assert np.hypot(*st.pos_enu_m[:2]) < 0.3  # landed at home
        if not ap.armed:
            break
    assert z_max == pytest.approx(5.0, abs=0.3)
    assert touchdown is not None and not ap.armed
    disarm = [e.t_s for e in ap.events if e.text == "disarmed (landed)"][0]
    assert disarm - touchdown == pytest.approx(2.0, abs=0.25)


def test_that_telemetry_converts_enu_flu_state_to_ned_frd_messages():
    from sitl_mock.telemetry import PX4_HOME, TelemetryBuilder

    ap, sim = _autopilot(Px4Autopilot)
    sim.reset(pos_enu_m=(3.0, 4.0, 0.0), yaw_rad=math.pi / 2)  # 3 m east, 4 m north, facing north
    ap.st = sim.state()
    tb = TelemetryBuilder(ap, PX4_HOME)
    lpos = tb.local_position_ned()
    assert (lpos.x, lpos.y, lpos.z) == pytest.approx((4.0, 3.0, 0.0))
    att = tb.attitude()
    assert att.yaw == pytest.approx(0.0, abs=1e-9)  # ENU yaw pi/2 = heading north
    gpos = tb.global_position_int()
    assert gpos.lat > int(PX4_HOME.lat_deg * 1e7) and gpos.lon > int(PX4_HOME.lon_deg * 1e7)
    assert gpos.hdg in (0, 36000)
    q = tb.attitude_quaternion()
    assert (q.q1, q.q2, q.q3, q.q4) == pytest.approx((1.0, 0.0, 0.0, 0.0), abs=1e-9)


def test_that_scenario_c_payload_is_an_uncertainty_the_hover_thrust_does_not_know():
    from asmc_offboard.sim.scenarios import load_scenario

    profile = load_scenario("C", nominal_mass_kg=load_vehicle().mass_kg).profile  # 0.83 kg until 5 s; the autopilot assumes 0.65 kg
    results = {}
    for thrust in (0.5, 0.5 * 0.83 / 0.65 * 1.02):
        ap, sim = _autopilot(Px4Autopilot, profile=profile)

        def stream(a, t, thrust=thrust):
            if round(t / 0.002) % 10 == 0:
                a.handle_attitude_target(_AttTarget(thrust=thrust), t)
            if t >= 1.2 and not a.armed:
                assert a.set_mode(6, 0) == 0 and a.arm_request(False) == 0

        _run(ap, sim, 3.0, every=stream)
        st = sim.state()
        results[thrust] = st.pos_enu_m[2]
        assert st.mass_kg == pytest.approx(0.83)
    low, high = results.values()
    assert low == pytest.approx(0.0, abs=1e-6)  # MPC_THR_HOVER thrust cannot lift the payload
    assert high > 0.02  # thrust scaled by the true mass does


def test_that_thrust_body_is_read_from_the_mavlink2_extension_bytes():
    from sitl_mock.setpoints import thrust_body_of

    enc = ml.MAVLink(None, srcSystem=245, srcComponent=190)
    msg = ml.MAVLink_set_attitude_target_message(0, 1, 1, 128 | 32, [1, 0, 0, 0], 0, 0, 0, 0.0)
    frame = bytearray(msg.pack(enc))
    # append the extension (0, 0, -0.6) the way a newer MAVLink library would, and re-CRC
    ext = struct.pack("<3f", 0.0, 0.0, -0.6)
    payload = bytes(frame[10:10 + frame[1]]).ljust(39, b"\0") + ext
    hdr = bytearray(frame[:10])
    hdr[1] = len(payload)
    crc = mavutil.x25crc(bytes(hdr[1:]) + payload)
    crc.accumulate(bytes([ml.MAVLink_set_attitude_target_message.crc_extra]))
    wire = bytes(hdr) + payload + struct.pack("<H", crc.crc)
    parsed = ml.MAVLink(None).parse_char(wire)
    assert parsed.get_type() == "SET_ATTITUDE_TARGET"
    assert thrust_body_of(parsed) == pytest.approx((0.0, 0.0, -0.6))
