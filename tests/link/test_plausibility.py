"""The plausibility gate on telemetry, against values worked out by hand.

At dt = 0.02 s with the defaults (A = 20 m/s², margins 0.10 m, 0.5 m/s, 0.1 rad; 10 rad/s for
an attitude without body rates): position allowance 0.10 + 20·0.02²/8 = 0.101 m; velocity
0.5 + 20·0.02 = 0.9 m/s; attitude 0.1 + 10·0.02 = 0.30 rad. Beyond max_gap_s = 0.25 s the
allowances stop growing: 0.10 + 20·0.25²/8 = 0.25625 m. (The attitude with body rates, and the
claimed time against arrival, are in test_plausibility_clock.py.)
"""

from __future__ import annotations

import math
import time

import pytest

from asmc_offboard.errors import ImplausibleTelemetry
from asmc_offboard.link.plausibility import PlausibilityGate, PlausibilityLimits, quat_angle_rad
from asmc_offboard.link.telemetry import TelemetryAssembler


def _gate() -> PlausibilityGate:
    g = PlausibilityGate()
    g.active = True
    return g


def _qz(deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2
    return (math.cos(h), 0.0, 0.0, math.sin(h))


def test_that_the_quaternion_angle_is_the_rotation_between_them():
    assert quat_angle_rad(_qz(0), _qz(30)) == pytest.approx(math.radians(30))
    assert quat_angle_rad(_qz(170), _qz(-170)) == pytest.approx(math.radians(20))
    q = _qz(40)
    assert quat_angle_rad(q, tuple(-v for v in q)) == pytest.approx(0.0, abs=1e-7)  # same rotation


def test_that_a_position_follows_the_trapezoid_of_the_velocities():
    g = _gate()
    assert g.check_position(1.00, (0, 0, 1), (1, 0, 0)) is None
    # 1 m/s -> 1.2 m/s over 20 ms: trapezoid 0.022 m east; 0.101 m allowed around it
    assert g.check_position(1.02, (0.022 + 0.100, 0, 1), (1.2, 0, 0)) is None
    g2 = _gate()
    g2.check_position(1.00, (0, 0, 1), (1, 0, 0))
    why = g2.check_position(1.02, (0.022 + 0.102, 0, 1), (1.2, 0, 0))
    assert why is not None and "0.10 m away" in why


def test_that_velocity_steps_beyond_the_acceleration_bound_are_rejected():
    g = _gate()
    g.check_position(0.0, (0, 0, 1), (0, 0, 0))
    assert g.check_position(0.02, (0.0089, 0, 1), (0.89, 0, 0)) is None
    g = _gate()
    g.check_position(0.0, (0, 0, 1), (0, 0, 0))
    why = g.check_position(0.02, (0.0091, 0, 1), (0.91, 0, 0))
    assert why is not None and "velocity changed 0.91 m/s" in why


def test_that_a_persistent_offset_never_becomes_plausible_with_time():
    g = _gate()
    g.check_position(0.0, (0, 0, 1), (0, 0, 0))
    for t in (0.02, 0.1, 0.25, 0.5, 2.0, 10.0):
        assert g.check_position(t, (0.26, 0, 1), (0, 0, 0)) is not None, t
    assert g.check_position(10.02, (0.25, 0, 1), (0, 0, 0)) is None  # 0.25 < 0.25625


def test_that_attitude_steps_are_bounded_by_rate_and_margin():
    g = _gate()
    assert g.check_attitude(0.0, _qz(0)) is None
    assert g.check_attitude(0.02, _qz(17)) is None  # 0.297 rad < 0.30
    g = _gate()
    g.check_attitude(0.0, _qz(0))
    why = g.check_attitude(0.02, _qz(17.5))  # 0.305 rad
    assert why is not None and "turned 18°" in why


def test_that_a_clock_going_back_is_rejected():
    g = _gate()
    assert g.check_position(0.10, (0, 0, 0), (0, 0, 0)) is None
    why = g.check_position(0.04, (0, 0, 0), (0, 0, 0))  # 60 ms behind the reference
    assert why is not None and "clock went back 0.060 s" in why
    g = _gate()  # up to clock_back_s (50 ms): a reordered datagram, judged as such
    assert g.check_position(0.10, (0, 0, 0), (0, 0, 0)) is None
    assert g.check_position(0.06, (0, 0, 0), (0, 0, 0)) is None


def test_that_on_the_ground_a_persistent_jump_becomes_the_new_reference_after_half_a_second():
    g = PlausibilityGate()  # disarmed
    assert g.check_position(0.0, (0, 0, 0), (0, 0, 0)) is None
    for k in range(1, 25):  # 0.02 .. 0.48 s: the reset is still a candidate
        assert g.check_position(0.02 * k, (5, 0, 0), (0, 0, 0)) is not None, k
    assert g.check_position(0.52, (5, 0, 0), (0, 0, 0)) is None  # 0.50 s after it began
    assert g.resets == 1
    assert g.check_position(0.54, (5, 0, 0), (0, 0, 0)) is None


def test_that_forged_samples_between_real_ones_never_become_the_reference():
    g = PlausibilityGate()  # disarmed: where the mission origin will be taken
    for k in range(200):  # 4 s of real samples at the origin, each followed by a forged one
        t = 0.02 * k
        assert g.check_position(t, (0, 0, 0), (0, 0, 0)) is None
        assert g.check_position(t + 0.001, (2, 0, 1), (0, 0, 0)) is not None
    assert g.resets == 0
    assert g.conflict is not None and "two position streams" in g.conflict


def test_that_a_single_rejected_glitch_on_the_ground_is_no_conflict():
    g = PlausibilityGate()
    for k in range(100):
        t = 0.02 * k
        assert g.check_position(t, (0, 0, 0), (0, 0, 0)) is None
        if k == 10:
            assert g.check_position(t + 0.001, (2, 0, 1), (0, 0, 0)) is not None
    assert g.conflict is None and g.resets == 0


def test_that_armed_a_persistent_jump_stays_rejected():
    g = _gate()
    g.check_position(0.0, (0, 0, 1), (0, 0, 0))
    for k in range(1, 100):
        assert g.check_position(0.02 * k, (3, 0, 1), (0, 0, 0)) is not None
    assert g.resets == 0


def test_that_limits_must_be_positive():
    with pytest.raises(ValueError, match="pos_margin_m.*> 0"):
        PlausibilityLimits(pos_margin_m=0.0)


async def test_that_implausible_samples_that_keep_coming_raise_after_hold_after_s():
    """Real samples in between do not help: a forger that keeps sending holds the flight."""
    import asyncio

    tel = TelemetryAssembler(PlausibilityLimits(hold_after_s=0.05))
    tel.on_heartbeat(128, 0, time.monotonic())  # armed
    q_ned = (1.0, 0.0, 0.0, 0.0)
    boot_ms = 1000

    def pair(north_m: float) -> None:
        tel.on_local_position_ned(boot_ms, (north_m, 0, -1), (0, 0, 0), time.monotonic())
        tel.on_attitude_quaternion(boot_ms, q_ned, (0, 0, 0), time.monotonic())

    pair(0.0)
    assert (await tel.next(timeout_s=0.1)).sample_index == 1
    # one glitch alone: no hold (the run ends 0.1 s after it)
    boot_ms += 20
    pair(3.0)
    await asyncio.sleep(0.15)
    boot_ms += 20
    pair(0.0)
    assert (await tel.next(timeout_s=0.1)).sample_index == 2
    # a forged sample every 10 ms between the real ones: held after 0.05 s
    t0 = time.monotonic()
    for _ in range(8):
        boot_ms += 10
        pair(0.0)
        tel.on_local_position_ned(boot_ms, (3.0, 0, -1), (0, 0, 0), time.monotonic())
        await asyncio.sleep(0.01)
    with pytest.raises(ImplausibleTelemetry, match="implausible telemetry kept arriving"):
        while True:
            await tel.next(timeout_s=1.0)
    assert time.monotonic() - t0 < 1.0


def test_that_the_status_line_shows_security_counters_only_when_they_matter():
    from asmc_offboard.flight.status import security_status
    from asmc_offboard.link.base import LinkStats

    quiet = LinkStats(10, 0, 0, 5, 50.0, 0.1, 0.02, 10)
    assert security_status(quiet) == ""
    signed = LinkStats(10, 0, 0, 5, 50.0, 0.1, 0.02, 10, rx_rejected=7, signed=True)
    assert security_status(signed) == " signed rej=7 spoof=0 implaus=0"
    mavsdk = LinkStats(10, -1, -1, 5, 50.0, 0.1, 0.02, 10, rx_rejected=-1, rx_spoofed=-1,
                       rx_implausible=2)
    assert security_status(mavsdk) == " unsigned rej=n/a spoof=n/a implaus=2"
