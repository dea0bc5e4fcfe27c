"""The offboard control loop closed around the core's VehicleSim through an in-memory Link.

No sockets: this checks the pilot (dt from vehicle time, thrust mapping through the hover
parameter, anti-windup, the rates-level torque -> body-rate conversion) before the end-to-end
flights against the mock vehicle in tests/flight/test_tracking_e2e.py and test_failsafe_e2e.py.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle
from fakes import SimLink
from flight_metrics import steady_rmse

from asmc_offboard.flight.log import read_flight_log
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import FlightMode, LandedState
from asmc_offboard.mission import compile_mission
from asmc_offboard.sim.profiles import AxisDisturbance, PlantProfile

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()

CIRCLE = {"safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 4], "z": [-0.5, 6]}},
          "segments": [
              {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
              {"kind": "hold", "duration_s": 1.0},
              {"kind": "trajectory", "shape": "rising_circle", "radius_m": 1.0,
               "omega_rad_s": 0.5, "climb_m_s": 0.1, "duration_s": 16.0, "ramp_s": 2.0},
              {"kind": "land", "speed_m_s": 0.5}]}

OFFBOARD = bundled_offboard(status_period_s=0.0, stream_before_s=1.0)


# Steady-state RMSE bounds: 3x the value measured on 2026-12-15 with the default configs (the
# loop is driven by simulated time only, so the value is the same every run): attitude 0.00106 m,
# rates 0.00346 m (0.00355 m from the north-facing start), payload 0.03542 m.
RMSE_BOUND_M = {CommandLevel.ATTITUDE: 3 * 0.00106, CommandLevel.RATES: 3 * 0.00355}


@pytest.mark.parametrize("level", [CommandLevel.ATTITUDE, CommandLevel.RATES])
async def test_that_the_rising_circle_is_tracked_in_closed_loop(tmp_path, level):
    link = SimLink(hover=0.5)
    mission = compile_mission(CIRCLE, "inline")
    result, _ = await fly_mission(link, mission, level, OFFBOARD, tmp_path / "log",
                                      handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    data, meta = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"{level.value}: steady-state RMSE {rmse:.5f} m over {len(data['t_boot_s'])} cycles")
    assert result.reason is ExitReason.FINISHED and meta["exit_reason"] == "finished"
    assert link.modes == [FlightMode.OFFBOARD, FlightMode.LAND] and not link.armed
    assert rmse < RMSE_BOUND_M[level]
    # dt came from the vehicle clock: 100 Hz telemetry
    assert np.median(data["dt_s"]) == pytest.approx(0.01, abs=1e-6)
    if level is CommandLevel.RATES:
        assert np.isfinite(data["rate_cmd_roll_rad_s"]).all()


async def test_that_a_payload_and_wrong_hover_parameter_are_absorbed(tmp_path):
    # true mass 0.83 kg against a nominal 0.65 kg, and a disturbance (scenario C-like)
    prof = PlantProfile(0.83, 0.65, 5.0, 15.0, {"x": AxisDisturbance(0.5, 0.5),
                                                 "z": AxisDisturbance(0.5, 0.4, step=0.5,
                                                                      t_step=10.0)})
    link = SimLink(hover=0.5, profile=prof)
    result, _ = await fly_mission(link, compile_mission(CIRCLE, "inline"),
                                  CommandLevel.ATTITUDE, OFFBOARD, tmp_path / "log",
                                  handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    data, _ = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"payload: steady-state RMSE {rmse:.5f} m")
    assert result.reason is ExitReason.FINISHED
    assert rmse < 3 * 0.03542


async def test_that_a_geofence_breach_ends_in_hold(tmp_path):
    doc = {"safety": {"geofence_enu_m": {"x": [-1, 1], "y": [-1, 1], "z": [-0.5, 3]}},
           "segments": [{"kind": "takeoff", "altitude_m": 1.0},
                        {"kind": "goto", "position_enu_m": [2.0, 0.0, 1.0], "speed_m_s": 0.8},
                        {"kind": "land"}]}
    mission = compile_mission(doc, "inline", check_fence=False)
    link = SimLink()
    result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                  tmp_path / "log", handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    data, meta = read_flight_log(tmp_path / "log")
    assert result.reason is ExitReason.SAFETY_BREACH and "geofence: x" in result.detail
    assert link.modes[-1] is FlightMode.HOLD and meta["handback_mode"] == "hold"
    assert 0.95 < data["pos_x_m"][-1] < 1.2  # stopped right at the fence


@pytest.mark.parametrize("level", [CommandLevel.ATTITUDE, CommandLevel.RATES])
async def test_that_a_vehicle_facing_north_tracks_a_mission_flown_facing_east(tmp_path, level):
    # The mission's yaw is absolute (0 = east); PX4 SITL boots facing north (ENU yaw π/2), so the
    # vehicle turns during takeoff. The attitude sent must tilt for the yaw it asks for.
    link = SimLink(hover=0.5)
    link.sim.reset(yaw_rad=np.pi / 2)
    result, _ = await fly_mission(link, compile_mission(CIRCLE, "inline"), level, OFFBOARD,
                                  tmp_path / "log", handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    data, _ = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"{level.value}, initial yaw 90°: steady-state RMSE {rmse:.5f} m")
    assert result.reason is ExitReason.FINISHED
    assert rmse < RMSE_BOUND_M[level]
    assert abs(data["yaw_rad"][-1]) < 0.05        # turned to the mission's yaw


def test_that_the_attitude_setpoint_tilts_towards_the_position_error_at_any_heading():
    # Vehicle 1 m west of a hovering reference whose yaw is 0 (east), while it still faces
    # north: the thrust axis of the quaternion sent must lean east (+x), whatever the heading.
    from asmc_offboard.flight.pilot import AsmcPilot
    from asmc_offboard.frames import quat_to_dcm
    hover = {"segments": [{"kind": "takeoff", "altitude_m": 1.0},
                          {"kind": "hold", "duration_s": 30.0}, {"kind": "land"}]}
    pilot = AsmcPilot(compile_mission(hover, "inline"), CommandLevel.ATTITUDE, OFFBOARD, CONTROLLER, VEHICLE)
    q_north = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))

    def tel(t, pos):
        return Telemetry(t, t, t, time.monotonic(), pos, (0.0, 0.0, 0.0), q_north,
                         (0.0, 0.0, np.pi / 2), (0.0, 0.0, 0.0), True, FlightMode.OFFBOARD, 0,
                         LandedState.IN_AIR, 1)
    pilot.begin(tel(0.0, (0.0, 0.0, 0.0)), 0.5)
    out = pilot.step(tel(10.0, (-1.0, 0.0, 1.0)), 0.0)     # during the hold at (0, 0, 1)
    thrust_axis_enu = quat_to_dcm(out.setpoint.q_enu_flu) @ np.array([0.0, 0.0, 1.0])
    assert thrust_axis_enu[0] > 0.05 and abs(thrust_axis_enu[1]) < 1e-6


def test_that_a_stopped_vehicle_clock_ends_the_flight_instead_of_repeating_forever():
    from asmc_offboard.errors import LinkTimeout
    from asmc_offboard.flight.mission_clock import MAX_CLOCK_REPEATS
    from asmc_offboard.flight.pilot import AsmcPilot
    hover = {"segments": [{"kind": "takeoff", "altitude_m": 1.0},
                          {"kind": "hold", "duration_s": 30.0}, {"kind": "land"}]}
    pilot = AsmcPilot(compile_mission(hover, "inline"), CommandLevel.ATTITUDE, OFFBOARD, CONTROLLER, VEHICLE)

    def tel(t):
        return Telemetry(t, t, t, time.monotonic(), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                         (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True,
                         FlightMode.OFFBOARD, 0, LandedState.IN_AIR, 1)
    pilot.begin(tel(5.0), 0.5)
    first = pilot.step(tel(5.02), 0.0)
    for _ in range(MAX_CLOCK_REPEATS):
        assert pilot.step(tel(5.02), 0.0) is first          # re-sent sample: same setpoint
    with pytest.raises(LinkTimeout, match="vehicle clock has not advanced"):
        pilot.step(tel(1.0), 0.0)                            # a reboot: the clock went back


# ----------------------------------------------------------------------------- anti-windup

def _hover_pilot(thrust_max_norm: float):
    import dataclasses

    from asmc_offboard.core import layout as L
    from asmc_offboard.flight.pilot import AsmcPilot
    hover = {"segments": [{"kind": "takeoff", "altitude_m": 1.0},
                          {"kind": "hold", "duration_s": 30.0}, {"kind": "land"}]}
    cfg = dataclasses.replace(OFFBOARD, thrust_max_norm=thrust_max_norm)
    pilot = AsmcPilot(compile_mission(hover, "inline"), CommandLevel.ATTITUDE, cfg, CONTROLLER, VEHICLE)

    def tel(t, z):
        return Telemetry(t, t, t, time.monotonic(), (0.0, 0.0, z), (0.0, 0.0, 0.0),
                         (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True,
                         FlightMode.OFFBOARD, 0, LandedState.IN_AIR, 1)

    def integrators():
        ch = pilot.outer._cs[L.CS_CH:L.CS_CH + 9].reshape(3, 3)
        return ch[:, 0].copy(), ch[:, 1].copy()          # ∫e and Γ̂ of x, y, z
    pilot.begin(tel(0.0, 0.0), 0.5)
    pilot.step(tel(15.0, 1.0), 0.0)  # in the hold, at its height (past the takeoff's leash)
    pilot.outer.reset()              # the next update starts the integrals afresh
    return pilot, tel, integrators


@pytest.mark.parametrize("thrust_max, holds", [(0.55, True), (1.0, False)])
def test_that_thrust_saturation_holds_the_outer_integrators(thrust_max, holds):
    # 1.5 m below the hold reference: the z channel asks for more than 0.55 of thrust
    pilot, tel, integrators = _hover_pilot(thrust_max)
    first = pilot.step(tel(20.0, -0.5), 0.0)
    assert (first.setpoint.thrust_norm == pytest.approx(0.55)) is holds
    ie0, g0 = integrators()
    pilot.step(tel(20.01, -0.5), 0.0)
    ie1, g1 = integrators()
    if holds:   # saturated last cycle: ∫e and Γ̂ of every channel held this cycle
        np.testing.assert_array_equal(ie1, ie0)
        np.testing.assert_array_equal(g1, g0)
    else:       # not saturated: the z integral moves by e dt = -1.5 m * 0.01 s
        assert ie1[2] - ie0[2] == pytest.approx(-1.5 * 0.01, rel=1e-9)
        assert g1[2] != g0[2]


# ----------------------------------------------------------------------------- signals

HOVER_SHORT = {"segments": [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
                            {"kind": "hold", "duration_s": 30.0},
                            {"kind": "land", "speed_m_s": 0.5}]}


def _send_at(n_at: int, sig, holder: dict):
    import os

    def on_sample(n):
        if n in n_at if isinstance(n_at, tuple) else n == n_at:
            holder.setdefault("sent", []).append(n)
            os.kill(os.getpid(), sig)
    return on_sample


class _SignalGuard:
    """A Python-level handler while the test runs, so a signal the session failed to catch is a
    test failure, not the death of the test process; the previous handler is put back after."""

    def __init__(self, sig):
        import signal
        self.sig, self.caught = sig, 0
        self._old = signal.signal(sig, self._handler)

    def _handler(self, *_):
        self.caught += 1

    def restore(self):
        import signal
        signal.signal(self.sig, self._old)


async def test_that_sigterm_in_flight_lands_and_waits_for_the_disarm(tmp_path):
    import signal
    holder: dict = {}
    link = SimLink(on_sample=_send_at(600, signal.SIGTERM, holder))   # 6 s: in the hold
    guard = _SignalGuard(signal.SIGTERM)
    try:
        result, _ = await fly_mission(link, compile_mission(HOVER_SHORT, "inline"),
                                      CommandLevel.ATTITUDE, OFFBOARD, tmp_path / "log", controller=CONTROLLER, vehicle=VEHICLE)
    finally:
        guard.restore()
    _, meta = read_flight_log(tmp_path / "log")
    assert holder["sent"] == [600] and guard.caught == 0     # the session's handler took it
    assert result.reason is ExitReason.INTERRUPTED and meta["exit_reason"] == "interrupted"
    assert link.modes == [FlightMode.OFFBOARD, FlightMode.LAND] and not link.armed
    assert result.handback_ok and not result.notes
    assert link.sim.state().on_ground


async def test_that_a_second_sigint_stops_waiting_for_a_landing_that_never_disarms(tmp_path):
    import signal
    holder: dict = {}
    # LAND never disarms; the first Ctrl-C at 6 s, the second 0.5 s of vehicle time later
    link = SimLink(land_disarms=False, on_sample=_send_at((600, 650), signal.SIGINT, holder))
    opts = bundled_offboard(status_period_s=0.0, stream_before_s=1.0, land_timeout_s=120.0)
    guard = _SignalGuard(signal.SIGINT)
    t0 = time.monotonic()
    try:
        result, _ = await fly_mission(link, compile_mission(HOVER_SHORT, "inline"),
                                      CommandLevel.ATTITUDE, opts, tmp_path / "log", controller=CONTROLLER, vehicle=VEHICLE)
    finally:
        guard.restore()
    assert holder["sent"] == [600, 650] and guard.caught == 0
    assert result.reason is ExitReason.INTERRUPTED
    assert link.modes == [FlightMode.OFFBOARD, FlightMode.LAND] and link.armed
    assert any("still armed" in n for n in result.notes)
    # the land wait was 120 s; the second Ctrl-C ended it (the whole flight took ~1-2 s idle)
    assert time.monotonic() - t0 < 60.0
