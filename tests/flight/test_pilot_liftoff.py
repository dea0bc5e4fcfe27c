"""The takeoff reference waits for the vehicle to leave the ground (flight/pilot.py).

Found on real ArduPilot Copter 4.7 SITL (2026-12-25): armed in GUIDED it sat 2.4 s on the ground
while its motors spooled up; the takeoff reference ran 0.7 m ahead, the outer loop's Γ̂z wound
to -2.1 m/s² against the ground, and the vehicle left it at 2.04 m/s, a speed breach of the
bundled hover mission (2 m/s). The mock, fitted to it, did the same. The pilot must hold the
mission clock while the reference leads by more than the leash, hold ∫e and Γ̂ on the ground, and
give up (a breach) if the vehicle never leaves it.
"""

from __future__ import annotations

import time

import pytest
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle

from asmc_offboard.core import layout as L
from asmc_offboard.flight.mission_clock import (
    LIFTOFF_HEIGHT_M,
    TAKEOFF_LEASH_M,
    TAKEOFF_WAIT_MAX_S,
    MissionClock,
)
from asmc_offboard.flight.pilot import AsmcPilot
from asmc_offboard.flight.types import CommandLevel
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import FlightMode, LandedState
from asmc_offboard.mission import SegmentKind, compile_mission

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()
OFFBOARD = bundled_offboard(status_period_s=0.0)
MISSION = compile_mission({"segments": [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
                                        {"kind": "hold", "duration_s": 5.0},
                                        {"kind": "land", "speed_m_s": 0.5}]}, "inline")
DT = 0.02


def _tel(t, z, vz=0.0):
    return Telemetry(t, t, t, time.monotonic(), (0.0, 0.0, z), (0.0, 0.0, vz),
                     (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True,
                     FlightMode.GUIDED, 0, LandedState.ON_GROUND, 1)


def _pilot():
    pilot = AsmcPilot(MISSION, CommandLevel.ATTITUDE, OFFBOARD, CONTROLLER, VEHICLE)
    pilot.begin(_tel(10.0, 0.0), 0.39)
    return pilot


def test_that_the_mission_clock_holds_while_the_vehicle_sits_on_the_ground():
    pilot = _pilot()
    outs = [pilot.step(_tel(10.0 + DT * k, 0.0), 0.0) for k in range(1, 151)]  # 3 s, no lift
    ref_z = MISSION.reference(outs[-1].mission_time_s).pos_enu_m[2]
    assert ref_z == pytest.approx(TAKEOFF_LEASH_M, abs=0.02)  # the reference waits at the leash
    assert outs[-1].mission_time_s < 1.2                       # not 3 s
    assert pilot.mission_clock_held_s > 1.8
    assert outs[-1].breach is None
    # the ground held the vehicle: the outer loop's adaptive estimate Γ̂ did not wind up, and
    # the thrust asked for stays well below the saturation the wind-up reached (0.708)
    gamma_hat = pilot.outer._cs[L.CS_CH:L.CS_CH + 9].reshape(3, 3)[:, 1]
    assert list(gamma_hat) == [0.0, 0.0, 0.0]
    assert outs[-1].setpoint.thrust_norm < 0.65


def test_that_the_clock_runs_again_once_the_vehicle_follows():
    pilot = _pilot()
    t = 10.0
    for _ in range(100):  # 2 s on the ground
        t += DT
        pilot.step(_tel(t, 0.0), 0.0)
    held = pilot.mission_clock_held_s
    t_m0 = pilot.step(_tel(t + DT, 0.0), 0.0).mission_time_s
    t += DT
    z = 0.0
    for _ in range(50):  # then it climbs, right on the reference
        t += DT
        z = MISSION.reference(pilot.clock._t_m + DT).pos_enu_m[2]
        out = pilot.step(_tel(t, z, 0.5), 0.0)
    assert z > LIFTOFF_HEIGHT_M
    assert out.mission_time_s == pytest.approx(t_m0 + 51 * DT, abs=2 * DT)
    assert pilot.mission_clock_held_s == pytest.approx(held + DT, abs=2 * DT)


def test_that_a_vehicle_that_never_leaves_the_ground_ends_the_flight():
    pilot = _pilot()
    t, out = 10.0, None
    for _ in range(int((TAKEOFF_WAIT_MAX_S + 2.0) / DT)):
        t += DT
        out = pilot.step(_tel(t, 0.0), 0.0)
        if out.breach:
            break
    assert out.breach is not None and "did not leave the ground" in out.breach
    assert TAKEOFF_WAIT_MAX_S < pilot.mission_clock_held_s < TAKEOFF_WAIT_MAX_S + 1.5


def test_that_a_clock_that_was_not_stepped_during_a_wait_resumes_at_the_leash():
    """`--controller autopilot` on ArduPilot streams nothing during its GUIDED takeoff: its
    first cycle comes 3.5 s after arming with the vehicle 0.07 m up. Real ArduPilot, before the
    shared clock: the mission was in its hold by then, a minimum-altitude breach at 0.13 m."""
    clock = MissionClock(MISSION, 0.1)
    clock.begin(10.0)
    assert clock.advance(13.5) is not None
    t_m = clock.mission_time(13.5, 0.07)
    ref = MISSION.reference(t_m)
    assert MISSION.segments[ref.segment_index].kind is SegmentKind.TAKEOFF
    assert ref.pos_enu_m[2] == pytest.approx(0.07 + TAKEOFF_LEASH_M, abs=1e-6)
    assert clock.held_s == pytest.approx(3.5 - t_m, abs=1e-6)
    # from there the clock runs with the vehicle's while it follows
    assert clock.mission_time(13.52, ref.pos_enu_m[2]) == pytest.approx(t_m + 0.02, abs=1e-9)


def test_that_the_clock_never_runs_backwards_when_the_vehicle_sinks():
    clock = MissionClock(MISSION, 0.1)
    clock.begin(0.0)
    t1 = clock.mission_time(1.0, 0.3)
    assert clock.mission_time(1.02, 0.0) >= t1


def test_that_a_vehicle_that_climbs_slower_than_the_reference_is_waited_for_not_failed():
    """Real PX4's own controller with a 30 % payload climbed 0.1+ m behind the takeoff reference
    the whole way: that is a flight, not a vehicle stuck on the ground (it ended as a 'did not
    leave the ground' breach 1.34 m up before the wait counted only time on the ground)."""
    clock = MissionClock(MISSION, 0.1)
    clock.begin(0.0)
    t_boot, t_m = 0.0, 0.0
    takeoff_s = MISSION.segments[0].duration_s
    while t_m < takeoff_s and t_boot < 60.0:  # the vehicle climbs at 0.06 m/s, 8x too slow
        t_boot += DT
        t_m = clock.mission_time(t_boot, min(0.06 * t_boot, 1.0), 0.06)
    assert t_m >= takeoff_s          # the takeoff was flown to its end, at the vehicle's pace
    assert 12.0 < t_boot < 17.0      # 1 m at 0.06 m/s, less the leash
    assert clock.held_s > TAKEOFF_WAIT_MAX_S and not clock.waited_too_long
    assert clock.held_on_ground_s < 1.0  # only the first 0.83 s, below 5 cm


def test_that_a_vehicle_that_stops_climbing_in_the_takeoff_ends_the_flight():
    """Hovering 0.2 m up, unable to climb (too heavy, a weak motor): not on the ground, not
    climbing; the takeoff must not wait for it forever."""
    pilot = _pilot()
    t, out = 10.0, None
    for _ in range(int((TAKEOFF_WAIT_MAX_S + 3.0) / DT)):
        t += DT
        out = pilot.step(_tel(t, 0.2, 0.0), 0.0)
        if out.breach:
            break
    assert out.breach is not None and "stopped climbing in the takeoff" in out.breach
    assert pilot.clock.held_stalled_s > TAKEOFF_WAIT_MAX_S
