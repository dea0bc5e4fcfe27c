"""Link layer pieces without sockets: URL table, mode tables, parameter encoding, tlog."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard.link import AutopilotKind, FlightMode, resolve_url
from asmc_offboard.link.modes import (
    ARDUPILOT_COPTER_MODES,
    PX4_MODES,
    decode_mode,
    encode_mode,
    offboard_mode,
    px4_custom_mode,
)
from asmc_offboard.link.params import decode_param_value, encode_param_value
from asmc_offboard.link.tlog import TlogWriter

PX4, AP = AutopilotKind.PX4, AutopilotKind.ARDUPILOT


@pytest.mark.parametrize(
    "url, backend, inner",
    [
        ("udpin:0.0.0.0:14540", "pymavlink", "udpin:0.0.0.0:14540"),
        ("udpout:127.0.0.1:14550", "pymavlink", "udpout:127.0.0.1:14550"),
        ("tcp:127.0.0.1:5760", "pymavlink", "tcp:127.0.0.1:5760"),
        ("tcpin:0.0.0.0:5760", "pymavlink", "tcpin:0.0.0.0:5760"),
        ("/dev/ttyACM0,921600", "pymavlink", "/dev/ttyACM0,921600"),
        ("pymavlink+udpin:0.0.0.0:14540", "pymavlink", "udpin:0.0.0.0:14540"),
        ("mavsdk+udpin://0.0.0.0:14540", "mavsdk", "udpin://0.0.0.0:14540"),
        ("mavsdk+tcp://127.0.0.1:5760", "mavsdk", "tcp://127.0.0.1:5760"),
    ],
)
def test_that_urls_pick_backends_from_the_table(url, backend, inner):
    assert resolve_url(url) == (backend, inner)


def test_that_an_explicit_backend_overrides_the_prefix_and_bad_urls_are_refused():
    assert resolve_url("udpin://0.0.0.0:14540", backend="mavsdk") == (
        "mavsdk",
        "udpin://0.0.0.0:14540",
    )
    with pytest.raises(ValueError, match="unrecognised connection URL 'http://x'"):
        resolve_url("http://x")
    with pytest.raises(ValueError, match="unknown link backend 'grpc'"):
        resolve_url("udpin:0.0.0.0:14540", backend="grpc")
    with pytest.raises(ValueError, match="non-empty"):
        resolve_url("  ")


def test_that_px4_modes_encode_as_spec_says():
    offboard = encode_mode(PX4, FlightMode.OFFBOARD)
    assert (
        offboard.param1_base_mode,
        offboard.param2_custom_mode,
        offboard.param3_custom_sub_mode,
    ) == (1.0, 6.0, 0.0)
    assert offboard.heartbeat_custom_mode == 6 << 16
    land = encode_mode(PX4, FlightMode.LAND)
    assert (land.param2_custom_mode, land.param3_custom_sub_mode) == (4.0, 6.0)
    assert land.heartbeat_custom_mode == 4 << 16 | 6 << 24
    assert decode_mode(PX4, px4_custom_mode(4, 3)) is FlightMode.HOLD
    assert decode_mode(PX4, px4_custom_mode(3)) is FlightMode.POSITION
    assert decode_mode(PX4, px4_custom_mode(4, 1)) is FlightMode.UNKNOWN  # AUTO.READY
    assert decode_mode(PX4, px4_custom_mode(6, 9)) is FlightMode.OFFBOARD  # sub ignored


@pytest.mark.parametrize("autopilot, table", [(PX4, PX4_MODES), (AP, ARDUPILOT_COPTER_MODES)])
def test_that_every_mode_round_trips_through_the_heartbeat(autopilot, table):
    for mode in table:
        assert decode_mode(autopilot, encode_mode(autopilot, mode).heartbeat_custom_mode) is mode


def test_that_ardupilot_modes_are_copter_numbers():
    assert encode_mode(AP, FlightMode.GUIDED).param2_custom_mode == 4.0
    assert encode_mode(AP, FlightMode.GUIDED_NOGPS).param2_custom_mode == 20.0
    assert encode_mode(AP, FlightMode.LAND).heartbeat_custom_mode == 9
    assert decode_mode(AP, 17) is FlightMode.BRAKE
    assert decode_mode(AP, 99) is FlightMode.UNKNOWN
    assert offboard_mode(AP) is FlightMode.GUIDED and offboard_mode(PX4) is FlightMode.OFFBOARD


def test_that_modes_an_autopilot_lacks_are_refused_by_name():
    with pytest.raises(ValueError, match="ArduPilot Copter has no flight mode OFFBOARD"):
        encode_mode(AP, FlightMode.OFFBOARD)
    with pytest.raises(ValueError, match="PX4 has no flight mode GUIDED"):
        encode_mode(PX4, FlightMode.GUIDED)
    with pytest.raises(ValueError, match="unknown autopilot 'inav'"):
        AutopilotKind.parse("inav")


def test_that_px4_integers_are_decoded_bytewise():
    # the integer 1 arrives as the float 1.4e-45 (docs/mavlink.md)
    assert decode_param_value(1.401298464324817e-45, 6, PX4) == 1
    assert decode_param_value(struct.pack("<i", -7), 6, PX4) == -7
    assert decode_param_value(struct.pack("<i", 10040), 6, PX4) == 10040
    assert decode_param_value(b"\xff\x00\x00\x00", 1, PX4) == 255  # UINT8
    assert decode_param_value(b"\xff\x00\x00\x00", 2, PX4) == -1  # INT8
    assert decode_param_value(struct.pack("<f", 0.5), 9, PX4) == 0.5
    # an int whose bytes are a float NaN survives when given as bytes
    assert decode_param_value(struct.pack("<i", -1), 6, PX4) == -1


def test_that_ardupilot_integers_arrive_as_floats():
    assert decode_param_value(8.0, 6, AP) == 8
    assert isinstance(decode_param_value(8.0, 6, AP), int)
    assert decode_param_value(0.39, 9, AP) == pytest.approx(0.39)
    assert encode_param_value(8, 6, AP) == 8.0


def _is_signalling_nan(value):
    bits = value & 0xFFFFFFFF
    return (bits >> 23) & 0xFF == 0xFF and bits & 0x7FFFFF and not bits & 0x400000


@given(st.integers(-(2**31), 2**31 - 1))
def test_that_px4_int32_encoding_round_trips_through_a_float32_field(value):
    if _is_signalling_nan(value):
        with pytest.raises(ValueError, match="signalling NaN"):
            encode_param_value(value, 6, PX4)
        return
    wire = encode_param_value(value, 6, PX4)
    assert decode_param_value(struct.pack("<f", wire), 6, PX4) == value


@pytest.mark.parametrize("value", [-8388607, -4194305, 2139095041])
def test_that_px4_ints_that_are_signalling_nans_are_refused(value):
    with pytest.raises(ValueError, match="signalling NaN"):
        encode_param_value(value, 6, PX4)


def test_that_bad_param_values_are_refused():
    with pytest.raises(ValueError, match="out of range"):
        encode_param_value(300, 1, PX4)
    with pytest.raises(ValueError, match="cannot take 1.5"):
        encode_param_value(1.5, 6, AP)
    with pytest.raises(ValueError, match="unsupported MAV_PARAM_TYPE 8"):
        decode_param_value(1.0, 8, PX4)
    with pytest.raises(ValueError, match="finite"):
        encode_param_value(math.inf, 9, PX4)


def test_that_a_tlog_is_readable_by_mavutil(tmp_path):
    path = tmp_path / "sub" / "flight.tlog"
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=191)
    writer = TlogWriter(path).open()
    for i in range(5):
        msg = mavlink2.MAVLink_heartbeat_message(18, 8, 0, i, 4, 3)
        writer.write(msg.pack(mav), wall_time_s=1_700_000_000.0 + i)
    writer.close()
    conn = mavutil.mavlink_connection(str(path))
    got = []
    while (m := conn.recv_match(type="HEARTBEAT")) is not None:
        got.append((m.custom_mode, m._timestamp))
    assert [g[0] for g in got] == [0, 1, 2, 3, 4]
    assert got[-1][1] == pytest.approx(1_700_000_004.0)
    assert path.stat().st_size == 5 * (8 + 21)  # 8-byte stamp + 21-byte MAVLink2 heartbeat
