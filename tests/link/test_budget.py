"""Serial link budget (link/budget.py), the loop's minimum rate (offboard.min_control_rate_hz) and
the session's measured-rate check before arming, against hand-computed answers (no sockets)."""

from __future__ import annotations

import dataclasses

import pytest
from bundled_configs import bundled_controller, bundled_offboard
from fakes import FakeLink
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.errors import LinkTooSlow
from asmc_offboard.flight.rate_need import min_control_rate_hz, plan_serial_link
from asmc_offboard.flight.session import OffboardSession
from asmc_offboard.flight.types import CommandLevel, Phase
from asmc_offboard.link import budget
from asmc_offboard.link.budget import (
    frame_bytes,
    plan_link,
    required_baud,
    sample_bytes,
    serial_baud,
    setpoint_bytes,
)
from asmc_offboard.link.modes import AutopilotKind

# ----------------------------------------------------------------------------- wire sizes


def _packed_len(msg, signed: bool) -> int:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    if signed:
        mav.signing.secret_key = bytes(range(32))
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = 1
    return len(msg.pack(mav))


# every field non-zero, so MAVLink 2's trailing-zero truncation cannot shorten the frame
FULL_MESSAGES = {
    "LOCAL_POSITION_NED": lambda: mavlink2.MAVLink_local_position_ned_message(
        1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
    "ATTITUDE_QUATERNION": lambda: mavlink2.MAVLink_attitude_quaternion_message(
        1, 1.0, 0.1, 0.1, 0.1, 1.0, 1.0, 1.0, [1.0, 0.1, 0.1, 0.1]),
    "SET_ATTITUDE_TARGET": lambda: mavlink2.MAVLink_set_attitude_target_message(
        1, 1, 1, 7, [1.0, 0.1, 0.1, 0.1], 1.0, 1.0, 1.0, 0.5),
    "HEARTBEAT": lambda: mavlink2.MAVLink_heartbeat_message(2, 3, 81, 4, 4, 3),
    "SYS_STATUS": lambda: mavlink2.MAVLink_sys_status_message(   # uint32 extensions: no zero byte
        1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0x01010101, 0x01010101, 0x01010101),
    "EXTENDED_SYS_STATE": lambda: mavlink2.MAVLink_extended_sys_state_message(1, 1),
}


@pytest.mark.parametrize("name", sorted(FULL_MESSAGES))
@pytest.mark.parametrize("signed", [False, True])
def test_that_the_wire_sizes_are_what_pymavlink_encodes(name, signed):
    assert frame_bytes(name, signed) == _packed_len(FULL_MESSAGES[name](), signed)


def test_that_a_sample_and_a_setpoint_have_their_hand_computed_sizes():
    # 10 header + 28 + 2 CRC  +  10 + 48 + 2;  +13 each when signed
    assert sample_bytes() == 40 + 60 == 100
    assert sample_bytes(signed=True) == 100 + 2 * 13
    assert setpoint_bytes() == 51 and setpoint_bytes(signed=True) == 64
    with pytest.raises(ValueError, match="known: "):
        frame_bytes("ODOMETRY")


# ----------------------------------------------------------------------------- URLs


@pytest.mark.parametrize(("url", "baud"), [
    ("/dev/ttyACM0,921600", 921600),
    ("/dev/ttyUSB0,57600", 57600),
    ("/dev/pts/3", 115200),                       # the pymavlink transport's default
    ("COM3,115200", 115200),
    ("pymavlink+/dev/ttyS1,57600", 57600),
    ("mavsdk+serial:///dev/ttyACM0:921600", 921600),
    ("mavsdk+serial:///dev/ttyACM0", 57600),       # MAVSDK's default
    ("serial:///dev/ttyUSB0:57600", 57600),        # the MAVSDK link's own url
    ("udpin:127.0.0.1:14540", None),
    ("tcp:127.0.0.1:5760", None),
    ("mavsdk+udpin://0.0.0.0:14540", None),
    ("udpout:com.example:14550", None),
])
def test_that_the_baud_rate_is_read_from_serial_urls_only(url, baud):
    assert serial_baud(url) == baud


@pytest.mark.parametrize("url", ["/dev/ttyUSB0,fast", "/dev/ttyUSB0,-9600", "COM3,0"])
def test_that_a_serial_url_with_a_bad_baud_rate_is_refused(url):
    with pytest.raises(ValueError, match="baud rate must be"):
        serial_baud(url)


# ----------------------------------------------------------------------------- plans


def test_that_57600_baud_lowers_the_rate_to_what_fits_in_60_percent():
    plan = plan_link(57600, requested_hz=50.0, min_control_rate_hz=24.0)
    # 5760 B/s; 60 % = 3456 B/s; other streams: HEARTBEAT 21 + 2 x SYS_STATUS 55 + 2 x ESS 14
    assert plan.wire_bytes_s == 5760.0
    assert plan.other_downlink_bytes_s == 21 + 110 + 28 == 159
    assert plan.max_telemetry_hz == pytest.approx((3456 - 159) / 100)       # 32.97
    assert plan.max_setpoint_hz == pytest.approx((3456 - 21) / 51)          # 67.35
    assert plan.rate_hz == 32.0 and plan.carries_loop
    assert plan.downlink_load == pytest.approx((32 * 100 + 159) / 5760)
    assert plan.uplink_load == pytest.approx((32 * 51 + 21) / 5760)
    assert plan.downlink_load <= 0.6 and plan.uplink_load <= 0.6
    assert "57600 baud" in plan.describe() and "32 Hz (lowered to fit)" in plan.describe()


def test_that_signing_costs_57600_baud_seven_samples_a_second():
    plan = plan_link(57600, 50.0, 24.0, signed=True)
    # other streams signed: 34 + 2 x 68 + 2 x 27 = 224 B/s; (3456 - 224) / 126 = 25.65
    assert plan.other_downlink_bytes_s == 224
    assert plan.rate_hz == 25.0 and plan.carries_loop


def test_that_921600_baud_keeps_the_requested_rate():
    plan = plan_link(921600, 50.0, 36.0)
    assert plan.rate_hz == 50.0 and plan.carries_loop
    assert plan.max_telemetry_hz == pytest.approx((55296 - 159) / 100)     # 551
    assert "lowered" not in plan.describe()


def test_that_a_link_below_the_loop_minimum_is_refused_naming_baud_and_rates():
    plan = plan_link(57600, 50.0, 36.0)
    assert not plan.carries_loop
    text = plan.refusal("roll channel")
    assert "57600-baud" in text and "at most 32" in text and ">= 36 Hz" in text
    assert "(roll channel)" in text and "not arming" in text
    assert ">= 115200 baud" in text       # 115200 carries 50 Hz > 36: the smallest standard one


def test_that_the_uplink_can_be_the_limit():
    # a busy uplink (e.g. another companion process): 3456 - 3000 = 456 B/s -> 8 setpoints/s
    plan = plan_link(57600, 50.0, 5.0, other_uplink_bytes_s=3000.0)
    assert plan.max_setpoint_hz == pytest.approx(456 / 51)
    assert plan.rate_hz == 8.0


def test_that_the_required_baud_is_the_smallest_standard_rate_that_carries_it():
    assert required_baud(24.0) == 57600          # 38400: (2304 - 159) / 100 = 21 < 24
    assert required_baud(36.0) == 115200
    assert required_baud(200.0) == 460800        # 230400: (13824 - 159) / 100 = 136 < 200
    assert required_baud(1e6) == budget.STANDARD_BAUDS[-1]


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"baud": 0}, "baud = 0"),
    ({"baud": 57600.0}, "positive integer"),
    ({"requested_hz": 0.0}, "requested_hz"),
    ({"min_control_rate_hz": float("nan")}, "min_control_rate_hz"),
    ({"usable_fraction": 1.5}, r"usable_fraction = 1.5: allowed \(0, 1\]"),
])
def test_that_bad_plan_inputs_are_refused_naming_what_is_allowed(kwargs, match):
    args = {"baud": 57600, "requested_hz": 50.0, "min_control_rate_hz": 24.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        plan_link(**args)


# ----------------------------------------------------------------------------- loop minimum


def test_that_the_loop_minimum_comes_from_the_controller_gains():
    ctrl, off = bundled_controller(), bundled_offboard()
    att = min_control_rate_hz(ctrl, CommandLevel.ATTITUDE, off)
    # z: k1 + C2 + C_hat_max / Phi = 4 + 3 + 5 / 1 = 12 rad/s, at most 0.5 rad per sample
    assert att.loop == "z channel" and att.fastest_rad_s == 12.0 and att.min_rate_hz == 24.0
    rates = min_control_rate_hz(ctrl, CommandLevel.RATES, off)
    # the rates level's own roll gains (configs/offboard.yaml): 6 + 8 + 4 / 1 = 18 rad/s; its
    # command filter, 30 rad/s, is faster and sets the minimum: 30 / 0.5 = 60 Hz
    assert rates.loop == "command filter (rates level)" and rates.min_rate_hz == 60.0
    # the benchmark's sign(s) chatters at any rate: only its linear part, 4 + 3 = 7 -> 14 Hz
    assert min_control_rate_hz(ctrl, CommandLevel.ATTITUDE, off,
                               ControllerKind.BENCHMARK).min_rate_hz == 14.0
    # the PID cascade: velocity P (z 4) / rate P (20) gains
    assert min_control_rate_hz(ctrl, CommandLevel.ATTITUDE, off, ControllerKind.PID
                               ).min_rate_hz == 8.0
    assert min_control_rate_hz(ctrl, CommandLevel.RATES, off, ControllerKind.PID
                               ).min_rate_hz == 40.0


def test_that_faster_gains_need_a_faster_loop():
    ctrl, off = bundled_controller(), bundled_offboard()
    x = dataclasses.replace(ctrl.asmc.channel("x"), k1=10.0, c2=10.0, c_hat_max=5.0, boundary=0.5)
    fast = dataclasses.replace(ctrl, asmc=dataclasses.replace(
        ctrl.asmc, channels={**ctrl.asmc.channels, "x": x}))
    need = min_control_rate_hz(fast, CommandLevel.ATTITUDE, off)
    assert need.loop == "x channel" and need.fastest_rad_s == 30.0 and need.min_rate_hz == 60.0


def test_that_a_serial_url_too_slow_for_the_rates_level_is_refused_before_connecting_the_loop():
    ctrl, off = bundled_controller(), bundled_offboard()
    need = min_control_rate_hz(ctrl, CommandLevel.RATES, off)
    with pytest.raises(LinkTooSlow, match=r"57600-baud.*>= 60 Hz \(command filter"):
        plan_serial_link("/dev/ttyUSB0,57600", off.telemetry_rate_hz(CommandLevel.RATES), need)
    att = min_control_rate_hz(ctrl, CommandLevel.ATTITUDE, off)
    assert plan_serial_link("/dev/ttyUSB0,57600", off.session.telemetry_rate_hz, att).rate_hz == 32.0
    assert plan_serial_link("/dev/ttyACM0,921600", 100.0, need).rate_hz == 100.0
    assert plan_serial_link("udpin:127.0.0.1:14540", 100.0, need) is None


# ----------------------------------------------------------------------------- measured check

# the bundled offboard.yaml's session, with the timeouts shortened for a fake link
OPTS = bundled_offboard(stream_before_s=1.0, stale_after_s=0.2, status_period_s=0.0,
                        arm_timeout_s=2.0, land_timeout_s=1.0).session


class _Done:
    def wanted_params(self, autopilot):
        return ()

    def configure(self, params, autopilot=None):
        pass

    def begin(self, tel, hover):
        pass

    def step(self, tel, age):
        raise AssertionError("must not fly")


async def test_that_a_telemetry_rate_below_the_minimum_is_refused_before_arming():
    # the vehicle clock advances 50 ms a sample: 20 samples/s, the loop needs 24
    link = FakeLink(AutopilotKind.ARDUPILOT, vehicle_dt_s=0.05)
    link.url = "/dev/ttyUSB0,57600"
    session = OffboardSession(link, dataclasses.replace(OPTS, min_telemetry_rate_hz=24.0))
    with pytest.raises(LinkTooSlow, match=r"20\.0 samples/s over a 57600-baud serial link.*"
                                          r">= 24 Hz: not arming"):
        async with session:
            await session.fly(_Done())
    assert session.measured_telemetry_hz == pytest.approx(20.0)
    assert "set_mode" not in link.names() and "arm" not in link.names() and not link.armed
    assert Phase.ENGAGING not in session.result.phases
    assert session.result.detail.startswith("LinkTooSlow")


async def test_that_a_telemetry_rate_at_the_minimum_arms():
    link = FakeLink(AutopilotKind.PX4, vehicle_dt_s=0.02)   # 50 samples/s
    session = OffboardSession(link, dataclasses.replace(OPTS, min_telemetry_rate_hz=36.0))
    async with session:
        pass
    assert session.measured_telemetry_hz == pytest.approx(50.0)
    assert "arm" in link.names()
