"""TelemetryAssembler: pairing of position and attitude, frames, waiting semantics."""

from __future__ import annotations

import asyncio
import math
import time

import pytest

from asmc_offboard.errors import LinkTimeout
from asmc_offboard.link import AutopilotKind, FlightMode, LandedState
from asmc_offboard.link.modes import px4_custom_mode
from asmc_offboard.link.telemetry import TelemetryAssembler

POS = ((1.0, 2.0, -3.0), (0.1, 0.2, -0.3))
Q_IDENTITY_NED = (1.0, 0.0, 0.0, 0.0)
RATES = (0.01, 0.02, 0.03)


def assembler() -> TelemetryAssembler:
    tel = TelemetryAssembler()
    tel.autopilot = AutopilotKind.PX4
    return tel


def test_that_a_sample_needs_both_a_new_position_and_a_new_attitude():
    tel = assembler()
    tel.on_local_position_ned(1000, *POS, rx_monotonic_s=10.0)
    tel.on_local_position_ned(1020, *POS, rx_monotonic_s=10.02)
    assert tel.latest() is None  # positions alone never make a sample
    tel.on_attitude_quaternion(1025, Q_IDENTITY_NED, RATES, rx_monotonic_s=10.025)
    first = tel.latest()
    assert first is not None and first.sample_index == 1
    assert first.pos_time_boot_s == pytest.approx(1.020)  # the newest position
    assert first.time_boot_s == pytest.approx(1.025)
    assert first.received_monotonic_s == pytest.approx(10.025)
    tel.on_attitude_quaternion(1030, Q_IDENTITY_NED, RATES, rx_monotonic_s=10.03)
    assert tel.latest().sample_index == 1  # attitude alone: still the same sample
    tel.on_local_position_ned(1040, *POS, rx_monotonic_s=10.04)
    assert tel.latest().sample_index == 2


def test_that_a_sample_is_in_enu_flu_with_the_heartbeat_state():
    tel = assembler()
    tel.on_heartbeat(128 | 1, px4_custom_mode(6), rx_monotonic_s=time.monotonic())
    tel.on_landed_state(2)
    tel.on_local_position_ned(500, *POS, rx_monotonic_s=1.0)
    tel.on_attitude_euler(500, (0.1, -0.2, 0.3), RATES, rx_monotonic_s=1.0)
    s = tel.latest()
    assert s.pos_enu_m == (2.0, 1.0, 3.0)
    assert s.vel_enu_m_s == (0.2, 0.1, 0.3)
    assert s.euler_rad == pytest.approx((0.1, 0.2, math.pi / 2 - 0.3))
    assert s.yaw_rad == pytest.approx(math.pi / 2 - 0.3)
    assert s.body_rates_flu_rad_s == (0.01, -0.02, -0.03)
    assert s.armed and s.mode is FlightMode.OFFBOARD and s.landed_state is LandedState.IN_AIR
    assert s.custom_mode == 6 << 16


def test_that_non_finite_or_degenerate_messages_are_refused():
    tel = assembler()
    with pytest.raises(ValueError, match="non-finite"):
        tel.on_local_position_ned(0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), rx_monotonic_s=0.0)
    with pytest.raises(ValueError, match="zero or non-finite norm"):
        tel.on_attitude_quaternion(0, (0.0, 0.0, 0.0, 0.0), RATES, rx_monotonic_s=0.0)
    with pytest.raises(ValueError, match="non-finite"):
        tel.on_attitude_euler(0, (0.0, math.inf, 0.0), RATES, rx_monotonic_s=0.0)
    assert tel.latest() is None and tel.age_s() == math.inf


async def test_that_next_returns_at_once_when_a_newer_sample_exists_and_then_waits():
    tel = assembler()
    tel.on_local_position_ned(0, *POS, rx_monotonic_s=time.monotonic())
    tel.on_attitude_quaternion(0, Q_IDENTITY_NED, RATES, rx_monotonic_s=time.monotonic())
    assert (await tel.next(timeout_s=0.01)).sample_index == 1
    loop = asyncio.get_running_loop()
    loop.call_later(0.05, tel.on_local_position_ned, 20, *POS, time.monotonic())
    loop.call_later(0.06, tel.on_attitude_quaternion, 20, Q_IDENTITY_NED, RATES, time.monotonic())
    t0 = time.monotonic()
    second = await tel.next(timeout_s=10.0)
    # it waited for the pair (>= 0.05 s, so not at once) and returned on it, long before the
    # 10 s timeout (0.06 s idle; a loaded machine only delays the timer a little)
    assert second.sample_index == 2 and 0.04 < time.monotonic() - t0 < 5.0
    with pytest.raises(LinkTimeout, match=r"no new position \+ attitude telemetry within 0.050 s"):
        await tel.next(timeout_s=0.05)


async def test_that_next_without_any_telemetry_says_what_to_request():
    with pytest.raises(LinkTimeout, match="request_telemetry"):
        await assembler().next(timeout_s=0.01)


def test_that_rejections_are_counted_apart_while_armed():
    """On the ground a jump may be an estimator reset (real ArduPilot SITL: 6 attitude samples
    20° away while its EKF aligned its yaw, seconds after boot); armed it is what holds."""
    tel = assembler()
    t = 1000
    for k in range(5):
        tel.on_local_position_ned(t + 20 * k, *POS, rx_monotonic_s=10.0 + 0.02 * k)
    tel.on_local_position_ned(t + 100, (5.0, 2.0, -3.0), POS[1], rx_monotonic_s=10.1)  # 4 m away
    assert (tel.implausible, tel.implausible_armed) == (1, 0)
    tel.on_heartbeat(128 | 1, px4_custom_mode(6), rx_monotonic_s=10.11)  # armed, OFFBOARD
    tel.on_local_position_ned(t + 120, (5.0, 2.0, -3.0), POS[1], rx_monotonic_s=10.12)
    assert (tel.implausible, tel.implausible_armed) == (2, 1)


def test_that_a_reboot_is_a_clock_that_starts_again_and_stays_there():
    tel = assembler()
    for k in range(50):  # 1 s of the old clock, from 10 s
        tel.on_attitude_quaternion(10000 + 20 * k, Q_IDENTITY_NED, RATES, rx_monotonic_s=k * 0.02)
    # a forger's samples from an older clock, interleaved with the old one: not a reboot
    for k in range(30):
        tel.on_attitude_quaternion(2000 + 20 * k, Q_IDENTITY_NED, RATES, rx_monotonic_s=1 + k / 50)
        tel.on_attitude_quaternion(11000 + 20 * k, Q_IDENTITY_NED, RATES,
                                   rx_monotonic_s=1.01 + k / 50)
    assert tel.reboots == 0
    # the old clock gone, a new one from 0.1 s for 0.3 s: a reboot, counted once
    for k in range(40):
        tel.on_attitude_quaternion(100 + 20 * k, Q_IDENTITY_NED, RATES, rx_monotonic_s=3 + k / 50)
    assert tel.reboots == 1 and tel.last_reboot == "its clock went back from 11.6 s to 0.1 s"
