"""The offboard control loop closed around the core's VehicleSim through an in-memory Link.

No sockets: this checks the pilot (dt from vehicle time, thrust mapping through the hover
parameter, anti-windup, the rates-level torque -> body-rate conversion) before the end-to-end
flights against the mock vehicle in tests/test_offboard_e2e.py.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from asmc_offboard.config import load_vehicle
from asmc_offboard.flightlog import position_rmse_m, read_flight_log, steady_state_mask
from asmc_offboard.frames import quat_to_euler
from asmc_offboard.link.base import CommandAck, Link, LinkStats, Telemetry
from asmc_offboard.link.modes import AutopilotKind, FlightMode, LandedState
from asmc_offboard.mission import compile_mission
from asmc_offboard.offboard import fly_mission, load_offboard
from asmc_offboard.profiles import AxisDisturbance, PlantProfile
from asmc_offboard.session import CommandLevel, ExitReason
from asmc_offboard.vehicle_sim import VehicleSim


class SimLink(Link):
    """VehicleSim behind the Link interface: telemetry at `rate_hz` of simulated time, each
    next_telemetry() advances the physics one period with the last setpoint held. Thrust maps
    to newtons through the hover parameter and the *nominal* mass, as a real autopilot does."""

    def __init__(self, hover: float = 0.5, profile: PlantProfile | None = None,
                 rate_hz: float = 100.0) -> None:
        self.url, self.autopilot = "sim:", AutopilotKind.PX4
        self.target_system = self.target_component = 1
        self.vehicle = load_vehicle()
        self.sim = VehicleSim(self.vehicle, profile=profile)
        self.hover, self.period = hover, 1.0 / rate_hz
        self.mode, self.armed, self.n = FlightMode.POSITION, False, 0
        self.modes: list[FlightMode] = []
        self._rx = time.monotonic()

    def _tel(self) -> Telemetry:
        st = self.sim.state()
        from asmc_offboard.frames import euler_to_quat
        q = tuple(float(v) for v in euler_to_quat(st.euler_rad))
        return Telemetry(st.t_s, st.t_s, st.t_s, self._rx, tuple(st.pos_enu_m),
                         tuple(st.vel_enu_m_s), q, tuple(st.euler_rad),
                         tuple(st.body_rates_flu_rad_s), self.armed, self.mode, 0,
                         LandedState.ON_GROUND if st.on_ground else LandedState.IN_AIR, self.n)

    def latest_telemetry(self):
        return self._tel() if self.n else None

    async def next_telemetry(self, timeout_s):
        await asyncio.sleep(0)
        self.sim.advance(self.period)
        self.n += 1
        self._rx = time.monotonic()
        if self.mode is FlightMode.LAND:  # the autopilot's land: descend, disarm on the ground
            st = self.sim.state()
            self.sim.command_position((st.pos_enu_m[0], st.pos_enu_m[1], -1.0))
            if st.on_ground:
                self.armed = False
                self.sim.command_motors_off()
        elif self.mode is FlightMode.HOLD:
            st = self.sim.state()
            self.sim.command_position(st.pos_enu_m)
        return self._tel()

    def telemetry_age_s(self):
        return time.monotonic() - self._rx

    def heartbeat_age_s(self):
        return self.telemetry_age_s()

    def stats(self):
        return LinkStats(self.n, 0, 0, self.n, 100.0, 0.0, 0.0, self.n)

    async def request_message_interval(self, message, rate_hz, timeout_s=3.0):
        return None

    def set_healthy(self, healthy):
        return None

    async def get_param(self, name, timeout_s=3.0):
        return {"MPC_THR_HOVER": self.hover}[name]

    async def set_param(self, name, value, timeout_s=3.0):
        return value

    async def command_long(self, command, params=(), timeout_s=3.0):
        return CommandAck(command, 0, "MAV_RESULT_ACCEPTED")

    async def set_mode(self, mode, timeout_s=3.0, confirm=True):
        self.mode = mode
        self.modes.append(mode)

    async def arm(self, timeout_s=3.0):
        self.armed = True

    async def disarm(self, timeout_s=3.0, force=False):
        self.armed = False

    def _thrust_n(self, thrust_norm):
        return thrust_norm / self.hover * self.vehicle.mass_kg * self.vehicle.g_m_s2

    async def send_attitude_target(self, q_enu_flu, thrust_norm):
        if self.armed and self.mode is FlightMode.OFFBOARD:
            r, p, y = quat_to_euler(q_enu_flu)
            self.sim.command_attitude(r, p, y, self._thrust_n(thrust_norm))

    async def send_rates_target(self, rates_flu_rad_s, thrust_norm):
        if self.armed and self.mode is FlightMode.OFFBOARD:
            self.sim.command_body_rates(rates_flu_rad_s, self._thrust_n(thrust_norm))

    async def close(self):
        return None


CIRCLE = {"safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 4], "z": [-0.5, 6]}},
          "segments": [
              {"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
              {"kind": "hold", "duration_s": 1.0},
              {"kind": "trajectory", "shape": "rising_circle", "radius_m": 1.0,
               "omega_rad_s": 0.5, "climb_m_s": 0.1, "duration_s": 16.0, "ramp_s": 2.0},
              {"kind": "land", "speed_m_s": 0.5}]}

OFFBOARD = load_offboard(status_period_s=0.0, stream_before_s=1.0)


def steady_rmse(data):
    return position_rmse_m(data, steady_state_mask(data, settle_s=4.0, trim_end_s=2.0))


@pytest.mark.parametrize("level", [CommandLevel.ATTITUDE, CommandLevel.RATES])
async def test_that_the_rising_circle_is_tracked_in_closed_loop(tmp_path, level):
    link = SimLink(hover=0.5)
    mission = compile_mission(CIRCLE, "inline")
    result, _ = await fly_mission(link, mission, level, OFFBOARD, tmp_path / "log",
                                      handle_signals=False)
    data, meta = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"{level.value}: steady-state RMSE {rmse:.4f} m over {len(data['t_boot_s'])} cycles")
    assert result.reason is ExitReason.FINISHED and meta["exit_reason"] == "finished"
    assert link.modes == [FlightMode.OFFBOARD, FlightMode.LAND] and not link.armed
    assert rmse < 0.05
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
                                  handle_signals=False)
    data, _ = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"payload: steady-state RMSE {rmse:.4f} m")
    assert result.reason is ExitReason.FINISHED
    assert rmse < 0.10


async def test_that_a_geofence_breach_ends_in_hold(tmp_path):
    doc = {"safety": {"geofence_enu_m": {"x": [-1, 1], "y": [-1, 1], "z": [-0.5, 3]}},
           "segments": [{"kind": "takeoff", "altitude_m": 1.0},
                        {"kind": "goto", "position_enu_m": [2.0, 0.0, 1.0], "speed_m_s": 0.8},
                        {"kind": "land"}]}
    mission = compile_mission(doc, "inline", check_fence=False)
    link = SimLink()
    result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                  tmp_path / "log", handle_signals=False)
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
                                  tmp_path / "log", handle_signals=False)
    data, _ = read_flight_log(tmp_path / "log")
    rmse = steady_rmse(data)
    print(f"{level.value}, initial yaw 90°: steady-state RMSE {rmse:.4f} m")
    assert result.reason is ExitReason.FINISHED
    assert rmse < 0.05
    assert abs(data["yaw_rad"][-1]) < 0.05        # turned to the mission's yaw


def test_that_the_attitude_setpoint_tilts_towards_the_position_error_at_any_heading():
    # Vehicle 1 m west of a hovering reference whose yaw is 0 (east), while it still faces
    # north: the thrust axis of the quaternion sent must lean east (+x), whatever the heading.
    from asmc_offboard.frames import quat_to_dcm
    from asmc_offboard.offboard import AsmcPilot
    hover = {"segments": [{"kind": "takeoff", "altitude_m": 1.0},
                          {"kind": "hold", "duration_s": 30.0}, {"kind": "land"}]}
    pilot = AsmcPilot(compile_mission(hover, "inline"), CommandLevel.ATTITUDE, OFFBOARD)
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
    from asmc_offboard.offboard import MAX_CLOCK_REPEATS, AsmcPilot
    hover = {"segments": [{"kind": "takeoff", "altitude_m": 1.0},
                          {"kind": "hold", "duration_s": 30.0}, {"kind": "land"}]}
    pilot = AsmcPilot(compile_mission(hover, "inline"), CommandLevel.ATTITUDE, OFFBOARD)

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
