"""SET_POSITION_TARGET_LOCAL_NED for `fly --controller autopilot`: what the link puts on the wire
(frame, type_mask, ENU -> NED, yaw), read back by the mock's decoder, and the mock personalities'
rules for it (PX4 mavlink_receiver.cpp, ArduPilot GCS_MAVLINK_Copter.cpp / mode_guided.cpp)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bundled_configs import bundled_mock_options
from numpy.testing import assert_allclose

from asmc_offboard.flight.stream import PositionHold
from asmc_offboard.flight.types import PositionTarget
from asmc_offboard.link.wire import POSITION_TARGET_TYPE_MASK, position_target_ned
from sitl_mock import setpoints as spd
from sitl_mock.behaviours import Nav
from sitl_mock.protocol import mavlink as ml
from sitl_mock.vehicle import build_autopilot


def wire(pos, vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0), yaw=0.0, mask=None, frame=None):
    """The message the pymavlink backend sends for this ENU target, packed and parsed back."""
    t = position_target_ned(pos, vel, acc, yaw)
    msg = ml.MAVLink_set_position_target_local_ned_message(
        1234, 1, 1, t.coordinate_frame if frame is None else frame,
        t.type_mask if mask is None else mask, *t.pos_ned_m, *t.vel_ned_m_s, *t.acc_ned_m_s2,
        t.yaw_ned_rad, 0.0)
    mav = ml.MAVLink(None, srcSystem=255, srcComponent=191)
    mav.robust_parsing = False
    return mav.parse_char(msg.pack(mav))


def test_that_the_mask_uses_position_velocity_acceleration_and_yaw_and_ignores_yaw_rate():
    t = position_target_ned((1.0, 2.0, 3.0), (0.1, 0.2, 0.3), (0.01, 0.02, 0.03), 0.0)
    assert t.type_mask == POSITION_TARGET_TYPE_MASK == 2048
    assert t.type_mask & 0b111_111_111 == 0  # bits 0-8: no position / velocity / acc ignored
    assert not t.type_mask & 512 and not t.type_mask & 1024  # not force; yaw used
    assert t.coordinate_frame == 1  # MAV_FRAME_LOCAL_NED


@pytest.mark.parametrize("enu, ned", [((1.0, 2.0, 3.0), (2.0, 1.0, -3.0)),
                                      ((-0.5, 0.0, 1.2), (0.0, -0.5, -1.2))])
def test_that_every_vector_goes_from_enu_to_ned(enu, ned):
    t = position_target_ned(enu, enu, enu, 0.0)
    assert_allclose(t.pos_ned_m, ned)
    assert_allclose(t.vel_ned_m_s, ned)
    assert_allclose(t.acc_ned_m_s2, ned)


@pytest.mark.parametrize("yaw_enu, yaw_ned", [(0.0, math.pi / 2), (math.pi / 2, 0.0),
                                              (math.pi, -math.pi / 2), (-math.pi / 2, -math.pi)])
def test_that_yaw_from_east_anticlockwise_becomes_heading_from_north_clockwise(yaw_enu, yaw_ned):
    t = position_target_ned((0.0, 0.0, 1.0), (0, 0, 0), (0, 0, 0), yaw_enu)
    assert math.isclose(math.cos(t.yaw_ned_rad), math.cos(yaw_ned), abs_tol=1e-12)
    assert math.isclose(math.sin(t.yaw_ned_rad), math.sin(yaw_ned), abs_tol=1e-12)


@pytest.mark.parametrize("bad", [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1.0, 2.0)])
def test_that_a_non_finite_or_short_vector_is_refused(bad):
    with pytest.raises(ValueError, match="3 finite numbers"):
        position_target_ned(bad, (0, 0, 0), (0, 0, 0), 0.0)
    with pytest.raises(ValueError, match="yaw_rad"):
        position_target_ned((0, 0, 0), (0, 0, 0), (0, 0, 0), math.nan)


def test_that_the_wire_round_trip_gives_back_the_enu_target():
    msg = wire((1.0, -2.0, 3.0), (0.4, 0.5, -0.1), (0.2, -0.3, 0.05), 0.7)
    assert (msg.coordinate_frame, msg.type_mask) == (1, 2048)
    sp = spd.position_setpoint(spd.read_position_target(msg), 0.0, 0.0, per_axis=True)
    assert_allclose(sp.pos_enu_m, (1.0, -2.0, 3.0), atol=1e-6)
    assert_allclose(sp.vel_enu_m_s, (0.4, 0.5, -0.1), atol=1e-6)
    assert_allclose(sp.acc_enu_m_s2, (0.2, -0.3, 0.05), atol=1e-6)
    assert sp.yaw_rad == pytest.approx(0.7, abs=1e-6)


def test_that_px4_ignores_axis_by_axis_and_ardupilot_the_whole_group():
    # bit 2 (z position) and bit 10 (yaw) ignored
    msg = wire((1.0, 2.0, 3.0), (0.1, 0.2, 0.3), yaw=1.0, mask=2048 | 4 | 1024)
    f = spd.read_position_target(msg)
    px4 = spd.position_setpoint(f, 0.0, current_yaw_enu_rad=-0.3, per_axis=True)
    assert_allclose(px4.pos_enu_m[:2], (1.0, 2.0), atol=1e-6) and math.isnan(px4.pos_enu_m[2])
    assert px4.yaw_rad == -0.3  # yaw ignored: the current one
    copter = spd.position_setpoint(f, 0.0, current_yaw_enu_rad=-0.3, per_axis=False)
    assert copter.pos_enu_m is None  # any bit of a group ignores it (MAVLINK_SET_POS_TYPE_MASK)
    assert_allclose(copter.vel_enu_m_s, (0.1, 0.2, 0.3), atol=1e-6)


def test_that_position_hold_stays_where_it_began_or_follows():
    class Sample:
        def __init__(self, x):
            self.pos_enu_m, self.yaw_rad = (x, 0.0, 0.0), 0.25
    fixed, follow = PositionHold(), PositionHold(follow=True)
    assert fixed(Sample(1.0)) == PositionTarget((1.0, 0.0, 0.0), yaw_rad=0.25)
    assert fixed(Sample(2.0)).pos_enu_m == (1.0, 0.0, 0.0)
    follow(Sample(1.0))
    assert follow(Sample(2.0)).pos_enu_m == (2.0, 0.0, 0.0)
    assert math.isnan(fixed(Sample(3.0)).thrust_norm)  # no thrust is commanded


# --- the mock personalities -----------------------------------------------------------------

def autopilot(kind: str):
    return build_autopilot(bundled_mock_options(autopilot=kind, realism=False,
                                                ready_after_s=0.0))[0]


def run(ap, seconds: float, target=None, every_s: float = 0.02) -> None:
    """Tick ``seconds`` of sim time, sending ``target`` (a message) every ``every_s``."""
    n_every = round(every_s / 0.002)
    for i in range(round(seconds / 0.002)):
        if target is not None and i % n_every == 0:
            ap.handle_position_target(target, ap.t_s)
        ap.tick(0.002)


def px4_offboard_armed():
    ap = autopilot("px4")
    run(ap, 0.5)
    hold = wire((0.0, 0.0, 0.0))
    ap.handle_position_target(hold, ap.t_s)
    assert ap.set_mode(6 << 16) == ml.MAV_RESULT_ACCEPTED
    run(ap, 1.2, hold)
    assert ap.arm_request(False) == ml.MAV_RESULT_ACCEPTED
    return ap


def test_that_px4_takes_off_from_the_ground_onto_a_position_target_in_offboard():
    ap = px4_offboard_armed()
    run(ap, 6.0, wire((0.5, -0.3, 1.5), yaw=0.4))
    assert_allclose(ap.st.pos_enu_m, (0.5, -0.3, 1.5), atol=0.03)
    assert float(ap.st.euler_rad[2]) == pytest.approx(0.4, abs=0.02)
    assert ap.motor_outputs_norm() == pytest.approx((ap.hover_norm(),) * 4, abs=0.03)


def test_that_px4_refuses_another_frame_and_a_force_target_and_says_so():
    ap = px4_offboard_armed()
    assert ap.handle_position_target(wire((0, 0, 1), frame=6), ap.t_s) == "unsupported_frame"
    assert ap.handle_position_target(wire((0, 0, 1), mask=2048 | 512), ap.t_s) == \
        "force_not_supported"
    assert ap.handle_position_target(wire((0, 0, 1), mask=0xFFF), ap.t_s) == \
        "unusable_position_target"
    texts = [t for _, t in ap.statustexts]
    # STATUSTEXT carries 50 characters
    assert "SET_POSITION_TARGET_LOCAL_NED coordinate frame 6 unsupported"[:50] in texts
    assert "SET_POSITION_TARGET_LOCAL_NED force not supported" in texts
    assert "SET_POSITION_TARGET_LOCAL_NED invalid" in texts


def test_that_px4s_offboard_loss_failsafe_covers_position_targets():
    ap = px4_offboard_armed()
    run(ap, 4.0, wire((0.0, 0.0, 1.0)))
    run(ap, 1.5)  # COM_OF_LOSS_T = 1 s without a target
    assert ap.mode_name() == "POSCTL"
    assert any("offboard loss failsafe" in e.text for e in ap.events)


def copter_guided_armed():
    ap = autopilot("ardupilot")
    run(ap, 3.0)  # past "ArduPilot Ready"
    assert ap.set_mode(4) == ml.MAV_RESULT_ACCEPTED
    assert ap.arm_request(False) == ml.MAV_RESULT_ACCEPTED
    return ap


def test_that_a_landed_copter_ignores_position_targets_until_a_guided_takeoff_lifts_it():
    ap = copter_guided_armed()
    above = wire((0.3, 0.2, 1.5))
    run(ap, 3.0, above)
    assert float(ap.st.pos_enu_m[2]) < 0.01 and ap.landed()  # make_safe_ground_handling
    assert ap.handle_command(ml.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 1.0), 0.0) == [0]
    run(ap, 0.1)
    while float(ap.st.pos_enu_m[2]) < 0.25:
        run(ap, 0.02)
    assert ap.nav is Nav.TAKEOFF
    run(ap, 8.0, above)
    assert ap.nav is Nav.EXTERNAL
    assert_allclose(ap.st.pos_enu_m, (0.3, 0.2, 1.5), atol=0.03)


def test_that_copter_reinitialises_guided_on_a_bad_frame_or_combination_and_holds():
    ap = copter_guided_armed()
    ap.handle_command(ml.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 1.0), 0.0)
    run(ap, 4.0)
    before = ap.guided_reinits
    assert ap.handle_position_target(wire((0, 0, 2), frame=6), ap.t_s) == "unsupported_frame"
    # position + acceleration with velocity ignored: no guided sub-mode for it
    assert ap.handle_position_target(wire((0, 0, 2), mask=2048 | 56), ap.t_s) == \
        "invalid_combination"
    assert ap.handle_position_target(wire((0, 0, 2), mask=2048 | 512), ap.t_s) == "force_set"
    assert ap.guided_reinits == before + 3 and ap.nav is Nav.POS_HOLD
    here = np.array(ap.st.pos_enu_m)
    run(ap, 2.0)
    assert_allclose(ap.st.pos_enu_m, here, atol=0.05)  # brakes to a hold


def test_that_copter_holds_the_position_target_after_guid_timeout_without_its_velocity():
    ap = copter_guided_armed()
    ap.handle_command(ml.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 1.0), 0.0)
    run(ap, 4.0)
    # a target with a velocity that, were it still fed forward, would carry the copter away
    ap.handle_position_target(wire((0.0, 0.0, 1.0), vel=(1.0, 0.0, 0.0)), ap.t_s)
    run(ap, 8.0)  # GUID_TIMEOUT = 3 s: velocity and acceleration zeroed, position held
    assert_allclose(ap.st.pos_enu_m, (0.0, 0.0, 1.0), atol=0.05)
    assert abs(float(ap.st.vel_enu_m_s[0])) < 0.02


def test_that_each_autopilot_flies_targets_on_its_own_parameters():
    px4, copter = autopilot("px4"), autopilot("ardupilot")
    g = px4.position_gains()
    assert (g.pos_p_xy, g.vel_p_xy, g.vel_i_xy, g.vel_d_xy) == (0.95, 1.8, 0.4, 0.2)  # MPC_*
    assert (g.pos_p_z, g.vel_p_z, g.vel_i_z) == (1.0, 4.0, 2.0)
    c = copter.position_gains()
    assert (c.pos_p_xy, c.vel_p_xy, c.vel_i_xy, c.vel_d_xy) == (1.0, 2.0, 1.0, 0.25)  # PSC_*
    assert (c.pos_p_z, c.vel_p_z) == (1.0, 5.0)
    copter.params.set("PSC_POSXY_P", 1.5)
    assert copter.position_gains().pos_p_xy == 1.5


def test_that_motor_outputs_are_zero_disarmed_and_on_the_servo_message():
    from sitl_mock.telemetry import TelemetryBuilder
    ap = autopilot("px4")
    builder = TelemetryBuilder(ap, ap_home())
    assert ap.motor_outputs_norm() == (0.0, 0.0, 0.0, 0.0)
    msg = builder.build(ml.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
    assert (msg.port, msg.servo1_raw, msg.servo4_raw, msg.servo5_raw) == (0, 900, 900, 0)


def ap_home():
    from sitl_mock.telemetry import PX4_HOME
    return PX4_HOME
