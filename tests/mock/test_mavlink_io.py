"""The mock's MAVLink I/O without a running vehicle: stream scheduling on sim time, the link layer's
drop counters and reconnects (over real loopback sockets), telemetry messages built from the
simulated state (ENU/FLU -> NED/FRD), and SET_ATTITUDE_TARGET's MAVLink 2 extension bytes."""

from __future__ import annotations

import math
import socket
import struct
import time

import numpy as np
import pytest
from conftest_mock import autopilot_on_sim, free_port
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as ml

from sitl_mock.protocol import VehicleLink
from sitl_mock.px4 import Px4Autopilot
from sitl_mock.streams import StreamScheduler
from sitl_mock.telemetry import SUPPORTED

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


@pytest.mark.e2e   # a real UDP socket
def test_that_the_link_counts_and_drops_garbage_truncation_unknown_ids_and_wrong_targets():
    port = free_port()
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
    port = free_port(socket.SOCK_STREAM)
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


# --- messages built and parsed -----------------------------------------------------------------


def test_that_telemetry_converts_enu_flu_state_to_ned_frd_messages():
    from sitl_mock.telemetry import PX4_HOME, TelemetryBuilder

    ap, sim = autopilot_on_sim(Px4Autopilot)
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
