"""The personalities' rules without sockets: PX4 and ArduPilot Copter objects on a real VehicleSim,
stepped tick by tick (arming in offboard, the offboard-loss failsafe, which targets are obeyed and
in which frame, GPS origin, RTL, the payload the hover thrust does not know)."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_scenario
from conftest_mock import autopilot_on_sim
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.link.modes import px4_custom_mode
from sitl_mock.ardupilot import CopterAutopilot, CopterMode
from sitl_mock.autopilot import Nav
from sitl_mock.px4 import OFFBOARD_STREAM_MIN_S, Px4Autopilot


def _run(ap, sim, seconds: float, tick: float = 0.002, every=None) -> None:
    """``seconds`` of the autopilot's own tick (what MockVehicle runs), ``every`` before each."""
    for _ in range(int(round(seconds / tick))):
        if every is not None:
            every(ap, sim.t_s)
        ap.tick(tick)


class _AttTarget:
    def __init__(self, q=(1.0, 0.0, 0.0, 0.0), thrust=0.5, type_mask=7, rates=(0.0, 0.0, 0.0)):
        self.q, self.thrust, self.type_mask = list(q), thrust, type_mask
        self.body_roll_rate, self.body_pitch_rate, self.body_yaw_rate = rates
        self.thrust_body = [0.0, 0.0, 0.0]


def test_that_px4_arming_in_offboard_needs_one_second_of_setpoints():
    ap, sim = autopilot_on_sim(Px4Autopilot)
    assert ap.set_mode(px4_custom_mode(6, 0)) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_TEMPORARILY_REJECTED
    results = []

    def stream(a, t):
        if round(t / 0.002) % 10 == 0:  # 50 Hz
            a.handle_attitude_target(_AttTarget(thrust=0.0), t)
            if round(t / 0.002) % 50 == 0 and not a.armed:
                results.append((round(t, 3), a.arm_request(False)))

    _run(ap, sim, 1.5, every=stream)
    accepted = [t for t, r in results if r == ml.MAV_RESULT_ACCEPTED]
    assert accepted and accepted[0] == pytest.approx(OFFBOARD_STREAM_MIN_S, abs=0.11)
    assert all(r == ml.MAV_RESULT_TEMPORARILY_REJECTED for t, r in results if t < 0.99)


def test_that_px4_offboard_loss_switches_to_the_configured_mode_after_com_of_loss_t():
    ap, sim = autopilot_on_sim(Px4Autopilot)
    ap.params.set("COM_OBL_RC_ACT", 5)  # Hold
    ap.params.set("COM_OF_LOSS_T", 0.8)
    last = {}

    def stream(a, t):
        if t < 1.5 and round(t / 0.002) % 10 == 0:
            a.handle_attitude_target(_AttTarget(thrust=0.55), t)
            last["t"] = t
        if t >= 1.2 and not a.armed:
            assert a.set_mode(px4_custom_mode(6, 0)) == 0 and a.arm_request(False) == 0

    _run(ap, sim, 3.0, every=stream)
    fs = [e for e in ap.events if "failsafe" in e.text and "->" in e.text]
    assert ap.mode_name() == "AUTO.LOITER" and ap.nav is Nav.POS_HOLD
    assert fs and fs[0].t_s - last["t"] == pytest.approx(0.8, abs=0.0021)


def test_that_copter_ignores_bad_targets_and_reads_thrust_by_guid_options():
    ap, _ = autopilot_on_sim(CopterAutopilot)
    assert ap.handle_attitude_target(_AttTarget(), 0.0) == "not_guided"
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    assert ap.handle_attitude_target(_AttTarget(q=(1.01, 0, 0, 0)), 0.0) == "non_unit_quaternion"
    assert ap.handle_attitude_target(_AttTarget(q=(1.0005, 0, 0, 0)), 0.0) == "ok"
    assert ap.handle_attitude_target(_AttTarget(type_mask=3), 0.0) == "partial_rate_bits"
    assert ap.handle_attitude_target(_AttTarget(type_mask=0x47), 0.0) == "throttle_ignored"
    assert ap.guided_reinits == 1 and ap.nav is Nav.POS_HOLD
    assert ap.climb_rate_request_m_s(0.5) == 0.0
    assert ap.climb_rate_request_m_s(0.8) == pytest.approx(1.5)
    assert ap.climb_rate_request_m_s(0.0) == pytest.approx(-1.5)
    assert not ap.thrust_is_thrust()
    ap.params.set("GUID_OPTIONS", 8)
    assert ap.thrust_is_thrust()
    assert ap.thrust_norm_to_n(0.39) == pytest.approx(0.65 * 9.81)


def test_that_copter_needs_a_gps_origin_to_arm_in_guided_but_not_in_guided_nogps():
    # real Copter 4.7 SITL: GUIDED is accepted while disarmed before the EKF origin, the arming
    # check refuses; GUIDED_NOGPS arms; once armed, GUIDED needs the position
    ap, _ = autopilot_on_sim(CopterAutopilot, ready_after_s=40.0)
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_FAILED
    assert ap.set_mode(CopterMode.GUIDED_NOGPS) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_ACCEPTED
    assert ap.set_mode(CopterMode.GUIDED) == ml.MAV_RESULT_FAILED
    assert ap.set_mode(CopterMode.AUTO) == ml.MAV_RESULT_FAILED


class _PosTarget:
    def __init__(self, x=0.0, y=0.0, z=0.0, type_mask=0b110111111000, frame=1):
        self.coordinate_frame, self.type_mask = frame, type_mask
        self.x, self.y, self.z = x, y, z
        self.vx = self.vy = self.vz = 0.0
        self.afx = self.afy = self.afz = 0.0
        self.yaw = 0.0


def _offboard_flight(make_target, seconds: float):
    """PX4 in OFFBOARD, armed after 1.2 s of a 50 Hz stream of make_target(t)."""
    ap, sim = autopilot_on_sim(Px4Autopilot)

    def stream(a, t):
        if round(t / 0.002) % 10 == 0:
            target = make_target(t)
            kind = a.handle_position_target if isinstance(target, _PosTarget) else \
                a.handle_attitude_target
            assert kind(target, t) == "ok"
        if t >= 1.2 and not a.armed:
            assert a.set_mode(px4_custom_mode(6, 0)) == 0 and a.arm_request(False) == 0

    _run(ap, sim, seconds, every=stream)
    return ap, sim.state()


def test_that_px4_body_rate_targets_are_flown_in_frd():
    # yaw rate +0.5 rad/s FRD is clockwise from above: ENU yaw decreases; thrust via thrust_body
    def target(t):
        tgt = _AttTarget(type_mask=128 | 32, rates=(0.0, 0.0, 0.5))
        tgt.thrust_body = [0.0, 0.0, -0.52]
        return tgt

    ap, st = _offboard_flight(target, 3.2)
    assert st.body_rates_flu_rad_s[2] == pytest.approx(-0.5, abs=0.05)
    assert st.pos_enu_m[2] > 0.1  # 0.52 > hover 0.5: it climbs
    assert ap.setpoint.thrust_norm == pytest.approx(0.52)


def test_that_px4_position_targets_in_ned_move_the_vehicle_in_enu():
    ap, st = _offboard_flight(lambda t: _PosTarget(x=1.0, y=0.0, z=-1.5), 12.0)
    assert st.pos_enu_m == pytest.approx([0.0, 1.0, 1.5], abs=0.15)  # north -> ENU y
    # BODY_NED: PX4 takes velocity / acceleration in it (mavlink_receiver.cpp); not emulated
    assert ap.handle_position_target(_PosTarget(frame=8), 12.0) == "body_frame_not_emulated"


def test_that_copter_rtl_climbs_to_rtl_alt_flies_home_lands_and_disarms_two_seconds_later():
    ap, sim = autopilot_on_sim(CopterAutopilot)
    ap.params.set("RTL_ALT", 500)
    ap.params.set("LAND_SPEED", 150)
    assert ap.set_mode(CopterMode.GUIDED) == 0 and ap.arm_request(False) == 0
    assert ap.handle_command(ml.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 3.0), 584.0) == [0]
    _run(ap, sim, 4.0)
    pos = _PosTarget(x=4.0, y=-3.0, z=-3.0)  # NED: 4 m north, 3 m west
    for _ in range(3):
        assert ap.handle_position_target(pos, sim.t_s) == "ok"
        _run(ap, sim, 2.5)
    assert sim.state().pos_enu_m == pytest.approx([-3.0, 4.0, 3.0], abs=0.3)
    assert ap.handle_command(ml.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0,) * 7, 584.0) == [0]
    z_max, touchdown = 0.0, None
    for _ in range(200):
        _run(ap, sim, 0.1)
        st = sim.state()
        z_max = max(z_max, st.pos_enu_m[2])
        if touchdown is None and st.on_ground:
            touchdown = sim.t_s
            assert np.hypot(*st.pos_enu_m[:2]) < 0.3  # landed at home
        if not ap.armed:
            break
    assert z_max == pytest.approx(5.0, abs=0.3)
    assert touchdown is not None and not ap.armed
    disarm = [e.t_s for e in ap.events if e.text == "disarmed (landed)"][0]
    assert disarm - touchdown == pytest.approx(2.0, abs=0.25)


def test_that_scenario_c_payload_is_an_uncertainty_the_hover_thrust_does_not_know():

    profile = bundled_scenario("C").profile  # 0.83 kg until 5 s; the autopilot assumes 0.65 kg
    results = {}
    for thrust in (0.5, 0.5 * 0.83 / 0.65 * 1.02):
        ap, sim = autopilot_on_sim(Px4Autopilot, profile=profile)

        def stream(a, t, thrust=thrust):
            if round(t / 0.002) % 10 == 0:
                a.handle_attitude_target(_AttTarget(thrust=thrust), t)
            if t >= 1.2 and not a.armed:
                assert a.set_mode(px4_custom_mode(6, 0)) == 0 and a.arm_request(False) == 0

        _run(ap, sim, 3.0, every=stream)
        st = sim.state()
        results[thrust] = st.pos_enu_m[2]
        assert st.mass_kg == pytest.approx(0.83)
    low, high = results.values()
    assert low == pytest.approx(0.0, abs=1e-6)  # MPC_THR_HOVER thrust cannot lift the payload
    assert high > 0.02  # thrust scaled by the true mass does


@pytest.mark.parametrize("cls", [Px4Autopilot, CopterAutopilot])
def test_that_each_personality_defines_the_whole_declared_interface(cls):
    from sitl_mock.autopilot import AutopilotCore

    assert not getattr(cls, "__abstractmethods__", None)
    for name in ("kind", "mav_autopilot", "flight_sw_version", "capabilities", "usb_vendor_id",
                 "banner", "hover_param", "supports_signing_setup", "reports_commanded_thrust",
                 "disarm_in_air_refusal"):
        assert name in AutopilotCore.__annotations__ and hasattr(cls, name), name
    ap, sim = autopilot_on_sim(cls)
    with pytest.raises(TypeError, match="abstract"):
        AutopilotCore(sim, ap.vehicle, ap.params, 0.0)


@pytest.mark.parametrize(("cls", "custom_mode", "do_set_mode", "name"), [
    (Px4Autopilot, px4_custom_mode(4, 3), (1, 4, 3), "AUTO.LOITER"),
    (CopterAutopilot, int(CopterMode.GUIDED_NOGPS), (1, int(CopterMode.GUIDED_NOGPS), 0),
     "GUIDED_NOGPS"),
])
def test_that_set_mode_takes_the_heartbeat_custom_mode_as_do_set_mode_does(cls, custom_mode,
                                                                           do_set_mode, name):
    by_set_mode, _ = autopilot_on_sim(cls)
    by_command, _ = autopilot_on_sim(cls)
    assert by_set_mode.set_mode(custom_mode) == ml.MAV_RESULT_ACCEPTED
    results = by_command.handle_command(ml.MAV_CMD_DO_SET_MODE, (*do_set_mode, 0, 0, 0, 0), 0.0)
    assert set(results) == {ml.MAV_RESULT_ACCEPTED}
    assert by_set_mode.mode_name() == by_command.mode_name() == name
    assert by_set_mode.custom_mode() == by_command.custom_mode() == custom_mode
