"""Touchdown in the land segment hands over to the autopilot's LAND at once (flight/pilot.py).

Seen on real PX4 SIH: the estimate's altitude drifted +0.27 m over a flight, the vehicle sat on
the ground 0.12 m above the still-descending reference, and the horizontal channels wound up
against ground friction into a 35° tilt breach. The pilot must end the mission instead.
"""

from __future__ import annotations

import time

from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle

from asmc_offboard.flight.pilot import AsmcPilot
from asmc_offboard.flight.types import CommandLevel
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import FlightMode, LandedState
from asmc_offboard.mission import compile_mission

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()

MISSION = compile_mission({"segments": [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 1.0},
                                        {"kind": "hold", "duration_s": 1.0},
                                        {"kind": "land", "speed_m_s": 0.5}]}, "inline")
OFFBOARD = bundled_offboard(status_period_s=0.0)


def _tel(t, z, vz, landed=LandedState.IN_AIR):
    return Telemetry(t, t, t, time.monotonic(), (0.0, 0.0, z), (0.0, 0.0, vz),
                     (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True,
                     FlightMode.OFFBOARD, 0, landed, 1)


def _pilot_in_land():
    pilot = AsmcPilot(MISSION, CommandLevel.ATTITUDE, OFFBOARD, CONTROLLER, VEHICLE)
    pilot.begin(_tel(10.0, 0.0, 0.0), 0.5)
    land = MISSION.segments[-1]
    t_land = land.t0_s + 0.6 * land.duration_s                     # well inside the descent
    ref = MISSION.reference(t_land)
    return pilot, 10.0 + t_land, ref


def test_that_a_normal_descent_is_not_a_touchdown():
    pilot, t, ref = _pilot_in_land()
    out = pilot.step(_tel(t, ref.pos_enu_m[2], ref.vel_enu_m_s[2]), 0.0)
    assert not out.finished and not out.land_handover


def test_that_the_autopilots_on_ground_state_ends_the_land_segment():
    pilot, t, ref = _pilot_in_land()
    out = pilot.step(_tel(t, ref.pos_enu_m[2], ref.vel_enu_m_s[2], LandedState.ON_GROUND), 0.0)
    assert out.finished and out.land_handover


def test_that_stalling_above_the_descending_reference_is_a_touchdown():
    pilot, t, ref = _pilot_in_land()
    out = pilot.step(_tel(t, ref.pos_enu_m[2] + 0.12, 0.0), 0.0)       # PX4: 0.12 m, vz 0
    assert out.finished and out.land_handover
    pilot, t, ref = _pilot_in_land()
    out = pilot.step(_tel(t, ref.pos_enu_m[2] + 0.05, 0.0), 0.0)       # inside the margin
    assert not out.finished
