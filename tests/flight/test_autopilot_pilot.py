"""`AutopilotPilot` (fly --controller autopilot) without a vehicle: the target it sends is the
mission's reference from the arming origin, its log row leaves our commands NaN, and a link that
cannot send position targets is refused before anything is asked of the vehicle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle
from fakes import FakeLink
from numpy.testing import assert_allclose

from asmc_offboard.errors import SetpointUnsupported
from asmc_offboard.flight.autopilot_pilot import AUTOPILOT_CONTROLLER, AutopilotPilot
from asmc_offboard.flight.log import FlightLog, read_flight_log
from asmc_offboard.flight.mission_flight import fly_mission, takeoff_height_m
from asmc_offboard.flight.types import CommandLevel, PositionTarget
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import AutopilotKind, FlightMode, LandedState
from asmc_offboard.mission import compile_mission

MISSION = {
    "name": "ap-unit",
    "safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 3], "z": [-0.5, 4]},
               "max_speed_m_s": 2.0},
    "segments": [
        {"kind": "takeoff", "altitude_m": 1.5, "speed_m_s": 0.5},
        {"kind": "goto", "position_enu_m": [1.0, 0.0, 1.5], "speed_m_s": 0.5},
        {"kind": "land", "speed_m_s": 0.5},
    ],
}


def tel(t_s: float, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), motor=0.5) -> Telemetry:
    return Telemetry(t_s, t_s, t_s, t_s, tuple(pos), tuple(vel), (1.0, 0.0, 0.0, 0.0),
                     (0.0, 0.0, 0.3), (0.0, 0.0, 0.0), True, FlightMode.OFFBOARD, 0,
                     LandedState.IN_AIR, 1, motor_out_mean=motor)


def test_that_the_target_is_the_reference_from_the_arming_origin(tmp_path):
    mission = compile_mission(MISSION, "ap-unit")
    log = FlightLog(tmp_path, {"controller": "autopilot", "level": "attitude"}).open()
    pilot = AutopilotPilot(mission, log)
    origin = (0.4, -0.2, 0.1)
    up = (0.4, -0.2, 1.6)  # at the takeoff's altitude: the takeoff leash never holds the clock
    pilot.begin(tel(10.0, origin), 0.5)
    for k in range(1, 401):
        out = pilot.step(tel(10.0 + 0.02 * k, up), 0.0)
    log.close()
    ref = mission.reference(8.0)
    sp = out.setpoint
    assert isinstance(sp, PositionTarget)
    assert_allclose(sp.pos_enu_m, np.array(origin) + ref.pos_enu_m, atol=1e-9)
    assert_allclose(sp.vel_enu_m_s, ref.vel_enu_m_s, atol=1e-9)
    assert_allclose(sp.acc_enu_m_s2, ref.acc_enu_m_s2, atol=1e-9)
    assert sp.yaw_rad == pytest.approx(ref.yaw_rad)
    assert math.isnan(sp.thrust_norm)
    err = np.array(up) - (np.array(origin) + ref.pos_enu_m)
    assert out.pos_err_m == pytest.approx(float(np.linalg.norm(err)))
    data, meta = read_flight_log(tmp_path)
    assert meta["rows"] == 400
    assert np.isnan(data["thrust_n"]).all() and np.isnan(data["acc_cmd_x_m_s2"]).all()
    assert np.isnan(data["s_x"]).all() and np.isnan(data["roll_sp_rad"]).all()
    assert_allclose(data["motor_out_mean"], 0.5)
    assert_allclose(data["err_z_m"][-1], err[2], atol=1e-9)


def test_that_the_safety_limits_apply_as_for_the_other_controllers():
    pilot = AutopilotPilot(compile_mission(MISSION, "ap-unit"))
    pilot.begin(tel(0.0), 0.5)
    out = pilot.step(tel(5.0, (0.0, 0.0, 1.5), vel=(2.5, 0.0, 0.0)), 0.0)
    assert out.breach is not None and "speed" in out.breach


def test_that_the_takeoff_height_is_the_first_takeoff_segments():
    assert takeoff_height_m(compile_mission(MISSION, "ap-unit")) == pytest.approx(1.5)
    low = dict(MISSION, segments=[{"kind": "takeoff", "altitude_m": 0.3, "speed_m_s": 0.5},
                                  {"kind": "land", "speed_m_s": 0.5}])
    assert takeoff_height_m(compile_mission(low, "low")) == pytest.approx(0.5)


async def test_that_a_link_without_position_targets_is_refused_before_anything_is_asked(tmp_path):
    link = FakeLink(AutopilotKind.PX4)  # a Link without send_position_target
    with pytest.raises(SetpointUnsupported, match="SET_POSITION_TARGET_LOCAL_NED"):
        await fly_mission(link, compile_mission(MISSION, "ap-unit"), CommandLevel.ATTITUDE,
                          bundled_offboard(status_period_s=0.0), tmp_path / "log",
                          handle_signals=False, kind=AUTOPILOT_CONTROLLER,
                          controller=bundled_controller(), vehicle=bundled_vehicle())
    assert link.calls == [] and not (tmp_path / "log").exists()
