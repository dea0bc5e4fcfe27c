"""The in-flight safety limits (asmc_offboard/flight/safety.py), each on its own and through the real path.

Three levels, each of which a broken comparison must fail:
- `check_limits` itself: every geofence axis at both bounds (on the bound: inside; 1 cm beyond:
  a breach naming the axis, the value and the bound), tilt from roll and from pitch in both
  directions against the closed form cos(tilt) = cos(roll) cos(pitch), speed along every axis and
  as a 3-D norm, the minimum altitude only while airborne;
- `AsmcPilot.step`: the minimum altitude applies between takeoff and land only, and positions are
  taken relative to where the vehicle armed (the mission origin);
- a whole flight (`fly_mission` over `SimLink`, the core's simulated vehicle) whose reported state
  is made to breach one limit mid-flight: the session must end offboard into HOLD on that very
  sample, without sending the breaching setpoint.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle
from fakes import SimLink, replace_state
from hypothesis import given
from hypothesis import strategies as st

from asmc_offboard.flight.log import read_flight_log
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.pilot import AsmcPilot
from asmc_offboard.flight.safety import BreachKind, check_limits, tilt_rad
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import Telemetry
from asmc_offboard.link.modes import FlightMode, LandedState
from asmc_offboard.mission import SafetyLimits, SegmentKind, compile_mission

CONTROLLER, VEHICLE = bundled_controller(), bundled_vehicle()

LIM = SafetyLimits(geofence_x_m=(-2.0, 3.0), geofence_y_m=(-4.0, 1.5), geofence_z_m=(-0.5, 6.0),
                   max_tilt_rad=math.radians(30.0), max_speed_m_s=2.5, min_altitude_m=0.4)
INSIDE = np.array([0.5, -1.0, 2.0])
STILL = np.zeros(3)
FENCE = {"x": LIM.geofence_x_m, "y": LIM.geofence_y_m, "z": LIM.geofence_z_m}


def check(pos=INSIDE, vel=STILL, roll=0.0, pitch=0.0, airborne=True, limits=LIM):
    return check_limits(limits, np.asarray(pos, float), np.asarray(vel, float), roll, pitch,
                        airborne)


# ----------------------------------------------------------------------------- check_limits

def test_that_a_state_well_inside_every_limit_passes():
    assert check() is None
    assert check(airborne=False) is None


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("side", [0, 1])
def test_that_each_geofence_bound_is_inside_on_it_and_breached_just_beyond(axis, side):
    name = "xyz"[axis]
    bound = FENCE[name][side]
    on = INSIDE.copy()
    on[axis] = bound
    airborne = not (axis == 2 and side == 0)          # the z floor is below the minimum altitude
    assert check(on, airborne=airborne) is None       # on the bound: still inside
    beyond = on.copy()
    beyond[axis] = bound + (0.01 if side else -0.01)
    b = check(beyond)
    assert b is not None and b.kind is BreachKind.GEOFENCE
    assert b.value == pytest.approx(beyond[axis]) and b.limit == bound
    lo, hi = FENCE[name]
    assert b.message == f"geofence: {name} = {beyond[axis]:.2f} m outside [{lo:g}, {hi:g}] m"
    # the fence holds whatever the flight phase
    assert check(beyond, airborne=False).kind is BreachKind.GEOFENCE


def test_that_tilt_is_the_angle_between_body_z_and_world_z():
    # closed form: body z in the world is (sθ cφ·.., .., cφ cθ) for Z-Y-X, so cos(tilt) = cφ cθ
    assert tilt_rad(0.3, 0.0) == pytest.approx(0.3, abs=1e-12)
    assert tilt_rad(0.0, -0.4) == pytest.approx(0.4, abs=1e-12)
    assert tilt_rad(0.3, 0.4) == pytest.approx(math.acos(math.cos(0.3) * math.cos(0.4)), abs=1e-12)
    # 0.3 and 0.4 rad: cos 0.3 cos 0.4 = 0.955336 * 0.921061 = 0.879923, acos = 0.495096 rad
    assert tilt_rad(0.3, 0.4) == pytest.approx(0.495096, abs=1e-6)
    # against the rotation matrix R = Rz(ψ) Ry(θ) Rx(φ): tilt = angle of R e_z from e_z
    for roll, pitch, yaw in ((0.3, 0.4, 1.0), (-0.7, 0.2, -2.0), (0.05, -1.1, 0.3)):
        cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                                  math.sin(pitch), math.cos(yaw), math.sin(yaw))
        rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
        rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
        body_z = rz @ ry @ rx @ np.array([0.0, 0.0, 1.0])
        assert tilt_rad(roll, pitch) == pytest.approx(math.acos(body_z[2]), abs=1e-12)
    # a body rotated 90° about x then 90° about y points its z axis sideways: 90° of tilt
    assert tilt_rad(math.pi / 2, math.pi / 2) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("roll_sign, pitch_sign", [(1, 0), (-1, 0), (0, 1), (0, -1)])
def test_that_tilt_from_roll_or_pitch_either_way_is_inside_below_and_breached_above(
        roll_sign, pitch_sign):
    lim = LIM.max_tilt_rad
    below, above = lim - 0.005, lim + 0.005
    assert check(roll=roll_sign * below, pitch=pitch_sign * below) is None
    b = check(roll=roll_sign * above, pitch=pitch_sign * above)
    assert b is not None and b.kind is BreachKind.TILT
    assert b.value == pytest.approx(above, abs=1e-9) and b.limit == lim
    assert b.message == f"tilt {math.degrees(above):.1f} deg above 30.0 deg"
    assert check(roll=roll_sign * above, pitch=pitch_sign * above, airborne=False) is not None


def test_that_roll_and_pitch_each_inside_can_together_breach_the_tilt():
    each = 0.9 * LIM.max_tilt_rad                  # 27° each: 37.7° of tilt together
    b = check(roll=each, pitch=-each)
    assert b is not None and b.kind is BreachKind.TILT
    assert b.value == pytest.approx(math.acos(math.cos(each) ** 2))


def test_that_the_tilt_limit_itself_is_inside():
    lim = dataclass_replace(LIM, max_tilt_rad=tilt_rad(0.2, 0.1))
    assert check(roll=0.2, pitch=0.1, limits=lim) is None


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_that_speed_along_each_axis_either_way_is_breached_just_above_the_limit(axis, sign):
    v = np.zeros(3)
    v[axis] = sign * LIM.max_speed_m_s
    assert check(vel=v) is None                      # exactly at the limit: inside
    v[axis] = sign * (LIM.max_speed_m_s + 0.01)
    b = check(vel=v)
    assert b is not None and b.kind is BreachKind.SPEED
    assert b.value == pytest.approx(2.51) and b.limit == 2.5
    assert b.message == "speed 2.51 m/s above 2.5 m/s"


def test_that_speed_is_the_3d_norm_not_any_one_component():
    # (1.5, 1.5, 1.0): every component below 2.5, norm sqrt(5.5) = 2.345 -> inside;
    # (1.5, 1.5, 1.5): norm 2.598 -> breach
    assert check(vel=(1.5, 1.5, 1.0)) is None
    b = check(vel=(1.5, 1.5, 1.5))
    assert b.kind is BreachKind.SPEED and b.value == pytest.approx(math.sqrt(3 * 1.5 ** 2))


def test_that_the_minimum_altitude_applies_only_while_airborne():
    low = (0.5, -1.0, 0.39)                          # below min_altitude_m = 0.4, inside the fence
    b = check(low, airborne=True)
    assert b is not None and b.kind is BreachKind.MIN_ALTITUDE
    assert b.value == pytest.approx(0.39) and b.limit == 0.4
    assert b.message == "altitude 0.39 m below 0.4 m"
    assert check(low, airborne=False) is None         # takeoff / land: allowed
    assert check((0.5, -1.0, 0.4), airborne=True) is None    # on the limit: inside


def test_that_the_first_violated_limit_is_reported_fence_tilt_speed_altitude():
    everything = {"pos": (9.0, 0.0, 0.1), "vel": (5.0, 0.0, 0.0), "roll": 1.0}
    assert check(**everything).kind is BreachKind.GEOFENCE
    assert check(**{**everything, "pos": (0.0, 0.0, 0.1)}).kind is BreachKind.TILT
    assert check(pos=(0.0, 0.0, 0.1), vel=(5.0, 0.0, 0.0)).kind is BreachKind.SPEED


@given(st.floats(-10, 10), st.floats(-10, 10), st.floats(-3, 10),
       st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5),
       st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.booleans())
def test_that_check_limits_breaches_exactly_when_an_independent_reading_of_the_limits_does(
        x, y, z, vx, vy, vz, roll, pitch, airborne):
    pos, vel = (x, y, z), (vx, vy, vz)
    fence_ok = all(lo <= p <= hi for p, (lo, hi) in zip(pos, FENCE.values()))
    tilt_ok = math.cos(roll) * math.cos(pitch) >= math.cos(LIM.max_tilt_rad) - 1e-12
    speed_ok = vx * vx + vy * vy + vz * vz <= LIM.max_speed_m_s ** 2 + 1e-12
    alt_ok = not airborne or z >= LIM.min_altitude_m
    b = check(pos, vel, roll, pitch, airborne)
    margin_tilt = abs(math.acos(max(-1, min(1, math.cos(roll) * math.cos(pitch))))
                      - LIM.max_tilt_rad)
    if margin_tilt < 1e-9 or abs(math.sqrt(vx * vx + vy * vy + vz * vz) - 2.5) < 1e-9:
        return                                        # on a limit to rounding: either answer
    assert (b is None) == (fence_ok and tilt_ok and speed_ok and alt_ok)


def dataclass_replace(obj, **kw):
    import dataclasses
    return dataclasses.replace(obj, **kw)


# ----------------------------------------------------------------------------- the pilot

OFFBOARD = bundled_offboard(status_period_s=0.0, stream_before_s=1.0)
HOVER_DOC = {"safety": {"geofence_enu_m": {"x": [-2, 3], "y": [-4, 1.5], "z": [-0.5, 6]},
                        "min_altitude_m": 0.4, "max_tilt_deg": 30, "max_speed_m_s": 2.5},
             "segments": [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
                          {"kind": "hold", "duration_s": 20.0},
                          {"kind": "land", "speed_m_s": 0.5}]}
ORIGIN = (3.0, -2.0, 0.7)      # where the vehicle arms, in the autopilot's local frame


def _tel(t, pos, vel=(0.0, 0.0, 0.0), euler=(0.0, 0.0, 0.0)):
    from asmc_offboard.frames import euler_to_quat
    q = tuple(float(v) for v in euler_to_quat(euler))
    return Telemetry(t, t, t, 0.0, tuple(pos), tuple(vel), q, tuple(euler), (0.0, 0.0, 0.0), True,
                     FlightMode.OFFBOARD, 0, LandedState.IN_AIR, 1)


def _segment_times(mission):
    """A time inside each segment kind of the mission (mission time)."""
    out = {}
    for t in np.arange(0.05, mission.duration_s, 0.05):
        kind = mission.segments[mission.reference(float(t)).segment_index].kind
        out.setdefault(kind, float(t) + 0.3)   # a little way into the segment
    return out


def _pilot():
    mission = compile_mission(HOVER_DOC, "inline")
    pilot = AsmcPilot(mission, CommandLevel.ATTITUDE, OFFBOARD, CONTROLLER, VEHICLE)
    pilot.begin(_tel(10.0, ORIGIN), 0.5)   # armed at vehicle time 10 s
    return pilot, mission


def test_that_the_pilot_applies_the_minimum_altitude_between_takeoff_and_land_only():
    pilot, mission = _pilot()
    times = _segment_times(mission)
    assert set(times) == {SegmentKind.TAKEOFF, SegmentKind.HOLD, SegmentKind.LAND}
    low = np.add(ORIGIN, (0.0, 0.0, 0.2))          # 0.2 m above the origin, below 0.4
    for kind, t in sorted(times.items(), key=lambda kv: kv[1]):
        if kind is not SegmentKind.TAKEOFF:
            # it climbed to the reference first: the takeoff waits for the vehicle (a 0.10 m
            # leash, flight/mission_clock.py), so a vehicle still at 0.2 m is still taking off
            up = np.add(ORIGIN, mission.reference(t - 0.02).pos_enu_m)
            assert pilot.step(_tel(10.0 + t - 0.02, up), 0.0).breach is None, kind
        out = pilot.step(_tel(10.0 + t, low), 0.0)
        if kind is SegmentKind.HOLD:
            assert out.breach == "altitude 0.20 m below 0.4 m", kind
        else:
            assert out.breach is None, kind


def test_that_the_pilot_checks_the_fence_relative_to_where_the_vehicle_armed():
    pilot, mission = _pilot()
    t = 10.0 + _segment_times(mission)[SegmentKind.HOLD]
    # 2.9 m east of the origin is inside [-2, 3]; in the local frame that is x = 5.9 (outside)
    assert pilot.step(_tel(t, np.add(ORIGIN, (2.9, 0.0, 1.0))), 0.0).breach is None
    out = pilot.step(_tel(t + 0.01, np.add(ORIGIN, (3.05, 0.0, 1.0))), 0.0)
    assert out.breach == "geofence: x = 3.05 m outside [-2, 3] m"
    # below the origin by 0.6 m: the fence's z floor is -0.5 relative to the origin
    out = pilot.step(_tel(t + 0.02, np.add(ORIGIN, (0.0, 0.0, -0.6))), 0.0)
    assert out.breach == "geofence: z = -0.60 m outside [-0.5, 6] m"


def test_that_the_pilot_flies_towards_the_reference_offset_by_the_origin():
    # hovering 1 m above the origin during the hold is on the reference: the setpoint is level
    # and the error 0; the same position without the origin would be a 3.6 m error
    pilot, mission = _pilot()
    t = 10.0 + _segment_times(mission)[SegmentKind.HOLD] + 3.0
    out = pilot.step(_tel(t, np.add(ORIGIN, (0.0, 0.0, 1.0))), 0.0)
    assert out.pos_err_m == pytest.approx(0.0, abs=1e-9)
    assert out.breach is None


# ----------------------------------------------------------------------------- whole flights

T_INJECT = 6.0     # vehicle time of the fault: in the hold (takeoff ends ≈ 3.5 s after arming)


def _breach_cases():
    cases = []
    for axis, name in enumerate("xyz"):
        for side in (0, 1):
            bound = FENCE[name][side]
            rel = [0.0, 0.0, 1.0]
            rel[axis] = bound + (0.05 if side else -0.05)
            cases.append(pytest.param({"pos_rel": tuple(rel)}, f"geofence: {name} =",
                                      id=f"fence-{name}-{'hi' if side else 'lo'}"))
    over = LIM.max_tilt_rad + 0.02
    for r, p, tag in ((over, 0, "roll+"), (-over, 0, "roll-"), (0, over, "pitch+"),
                      (0, -over, "pitch-")):
        cases.append(pytest.param({"euler": (r, p, 0.0)}, "tilt ", id=f"tilt-{tag}"))
    for axis, name in enumerate("xyz"):
        v = [0.0, 0.0, 0.0]
        v[axis] = -(LIM.max_speed_m_s + 0.1) if axis == 1 else LIM.max_speed_m_s + 0.1
        cases.append(pytest.param({"vel": tuple(v)}, "speed 2.60 m/s", id=f"speed-{name}"))
    cases.append(pytest.param({"pos_rel": (0.0, 0.0, 0.3)}, "altitude 0.30 m below 0.4 m",
                              id="min-altitude"))
    return cases


@pytest.mark.parametrize("fault, message", _breach_cases())
async def test_that_a_breach_of_each_limit_mid_flight_ends_offboard_into_hold(tmp_path, fault,
                                                                              message):
    origin = np.array(ORIGIN)

    def tamper(tel):
        if tel.time_boot_s < T_INJECT - 1e-9 or not tel.armed:
            return tel
        kw = {}
        if "pos_rel" in fault:
            kw["pos_enu_m"] = tuple(float(v) for v in origin + fault["pos_rel"])
        if "vel" in fault:
            kw["vel_enu_m_s"] = fault["vel"]
        if "euler" in fault:
            kw["euler_rad"] = fault["euler"]
        return replace_state(tel, **kw)

    link = SimLink(frame_offset=ORIGIN, tamper=tamper)
    mission = compile_mission(HOVER_DOC, "inline")
    result, _ = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                  tmp_path / "log", handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    data, meta = read_flight_log(tmp_path / "log")
    assert result.reason is ExitReason.SAFETY_BREACH
    assert result.detail.startswith(message), result.detail
    assert link.modes == [FlightMode.OFFBOARD, FlightMode.HOLD]
    assert result.handback_mode is FlightMode.HOLD and result.handback_ok
    assert meta["exit_reason"] == "safety_breach" and meta["handback_mode"] == "hold"
    # caught on the first faulty sample, and the setpoint computed from it was not sent
    t = data["t_boot_s"]
    assert t[-1] >= T_INJECT - 1e-9 > t[-2]
    pilot_sent = [s for s in link.sent if s[0] >= T_INJECT - 1e-9 and s[2] != 0.5]
    assert pilot_sent == []   # only the hover setpoints (thrust = MPC_THR_HOVER) of the hand-back


async def test_that_a_flight_without_a_fault_at_an_offset_origin_finishes_without_a_breach(tmp_path):
    link = SimLink(frame_offset=ORIGIN)
    mission = compile_mission(HOVER_DOC, "inline")
    result, pilot = await fly_mission(link, mission, CommandLevel.ATTITUDE, OFFBOARD,
                                      tmp_path / "log", handle_signals=False, controller=CONTROLLER, vehicle=VEHICLE)
    data, _ = read_flight_log(tmp_path / "log")
    assert result.reason is ExitReason.FINISHED, result.detail
    assert link.modes == [FlightMode.OFFBOARD, FlightMode.LAND]
    # the reference is the mission's, moved to where the vehicle armed
    np.testing.assert_allclose([data["ref_x_m"][0], data["ref_y_m"][0]], ORIGIN[:2], atol=1e-9)
    hold = data["segment_kind"] == data["segment_kind"][len(data["segment_kind"]) // 2]
    assert np.median(data["ref_z_m"][hold]) == pytest.approx(ORIGIN[2] + 1.0, abs=1e-6)
    # and the vehicle got there: max error in the hold (measured 0.0009 m; bound 3x that)
    assert max(pilot.errors_m[len(pilot.errors_m) // 3: len(pilot.errors_m) // 2]) < 0.003
