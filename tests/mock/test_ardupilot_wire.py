"""ArduPilot Copter personality over real TCP (mock in its own process, pymavlink client):
streams only on request, no local position before the GPS origin, C-cast parameters, GUIDED
takeoff, GUID_OPTIONS thrust semantics, non-unit quaternion and throttle-ignore targets,
GUID_TIMEOUT, LAND with auto-disarm."""

from __future__ import annotations

import math
import time

import pytest
from conftest_mock import Client, free_port, mock_process, quat_from_euler_ned
from pymavlink.dialects.v20 import ardupilotmega as ml

pytestmark = pytest.mark.e2e

GUIDED, GUIDED_NOGPS, LAND, STABILIZE = 4, 20, 9, 0
LEVEL = quat_from_euler_ned(0.0, 0.0, 0.0)


def _stream_targets(c: Client, q, thrust: float, sim_s: float, type_mask: int = 7):
    """Send SET_ATTITUDE_TARGET every 20 ms wall for ``sim_s`` of vehicle time; return the
    LOCAL_POSITION_NED messages seen meanwhile."""
    t0 = c.sim_time_s()
    seen = []
    while c.last_boot_ms / 1000.0 - t0 < sim_s:
        c.attitude_target(q, thrust, type_mask)
        seen += [m for m in c.drain(0.02) if m.get_type() == "LOCAL_POSITION_NED"]
    return seen


def _boot_ms(m) -> int | None:
    """The vehicle time a message is stamped with (ms since boot), None if it carries none."""
    if hasattr(m, "time_boot_ms"):
        return int(m.time_boot_ms)
    if hasattr(m, "time_usec"):
        return int(m.time_usec // 1000)
    return None


def _vz_up(msgs) -> float:
    """Mean climb rate [m/s] over a list of LOCAL_POSITION_NED messages."""
    a, b = msgs[0], msgs[-1]
    return -(b.z - a.z) / ((b.time_boot_ms - a.time_boot_ms) / 1000.0)


@pytest.fixture(scope="module")
def copter():
    port = free_port(__import__("socket").SOCK_STREAM)
    # speed-up 4: the GPS origin (sim 10 s) comes 2.5 s of wall time after the client connects,
    # room for the pre-GPS checks on a loaded machine (they also judge by the messages' own
    # timestamps, not by when they arrived)
    # Copter's rules on the wire, not tracking: the ideal vehicle (docs/mock.md)
    with mock_process(["--autopilot", "ardupilot", "--ideal", "--connect", f"tcpin:127.0.0.1:{port}",
                       "--speedup", "4", "--ready-after", "10"]) as mp:
        time.sleep(3.0)  # 12 s of sim time at speedup 4, if the clock were running
        c = Client(f"tcp:127.0.0.1:{port}")
        try:
            yield c, mp
        finally:
            c.close()


def test_that_copter_streams_only_on_request_and_has_no_local_position_before_gps(copter):
    c, _ = copter
    hb = c.hello()
    assert (hb.autopilot, hb.type, hb.custom_mode) == (ml.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                      ml.MAV_TYPE_QUADROTOR, STABILIZE)
    types = {m.get_type() for m in c.drain(0.3)}
    assert types <= {"HEARTBEAT"}, types
    for msg_id, hz in ((ml.MAVLINK_MSG_ID_ATTITUDE, 25), (ml.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 25),
                       (ml.MAVLINK_MSG_ID_SYS_STATUS, 4)):
        assert c.set_rate(msg_id, hz) == ml.MAV_RESULT_ACCEPTED
    c.mav.request_data_stream_send(1, 1, ml.MAV_DATA_STREAM_EXTENDED_STATUS, 4, 1)
    drained = c.drain(0.4)
    # ArduPilot SITL waits for its client before simulating: the clock started at connect,
    # so the first messages come before the GPS origin at 10 s
    stamped = [_boot_ms(m) for m in drained if _boot_ms(m) is not None]
    assert stamped and stamped[0] < 10_000, "the clock ran before the client connected"
    # the messages sent before the origin: up to the first one stamped at or after 10 s
    early = []
    for m in drained:
        if (_boot_ms(m) or 0) >= 10_000:
            break
        early.append(m)
    assert "LOCAL_POSITION_NED" not in {m.get_type() for m in drained
                                        if (_boot_ms(m) or 0) < 10_000}
    assert {"ATTITUDE", "SYS_STATUS", "EXTENDED_SYS_STATE", "GPS_RAW_INT"} <= {
        m.get_type() for m in early}
    sys_status = [m for m in early if m.get_type() == "SYS_STATUS"][-1]
    assert not sys_status.onboard_control_sensors_health & ml.MAV_SYS_STATUS_SENSOR_GPS
    assert [m for m in early if m.get_type() == "GPS_RAW_INT"][-1].fix_type < 3
    # as real Copter 4.7 SITL: GUIDED is accepted while disarmed before the EKF has an origin,
    # and the check happens at arming
    assert c.ack(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED) == ml.MAV_RESULT_ACCEPTED
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_FAILED
    assert c.ack(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED_NOGPS) == ml.MAV_RESULT_ACCEPTED

    c.wait_sim(10.1)
    pos = c.wait("LOCAL_POSITION_NED")
    assert abs(pos.z) < 0.05
    health = c.wait("SYS_STATUS").onboard_control_sensors_health
    assert health & ml.MAV_SYS_STATUS_SENSOR_GPS and health & ml.MAV_SYS_STATUS_PREARM_CHECK


def test_that_copter_params_travel_cast_to_float(copter):
    c, _ = copter
    opt = c.param_read("GUID_OPTIONS")
    assert (opt.param_type, opt.param_value) == (ml.MAV_PARAM_TYPE_INT32, 0.0)
    delay = c.param_read("DISARM_DELAY")
    assert (delay.param_type, delay.param_value) == (ml.MAV_PARAM_TYPE_INT8, 10.0)
    assert c.param_set("GUID_OPTIONS", 8.0, ml.MAV_PARAM_TYPE_INT32).param_value == 8.0
    assert c.param_set("GUID_OPTIONS", 2.5, ml.MAV_PARAM_TYPE_INT32).param_value == 8.0
    assert c.param_set("GUID_OPTIONS", 0.0, ml.MAV_PARAM_TYPE_INT32).param_value == 0.0
    assert c.param_read("MOT_THST_HOVER").param_value == pytest.approx(0.39)
    assert c.param_set("LAND_SPEED", 150.0, ml.MAV_PARAM_TYPE_INT16).param_value == 150.0


def test_that_copter_flies_guided_by_the_rules_recorded_from_arducopter(copter):
    c, _ = copter
    acks = c.command(ml.MAV_CMD_DO_SET_MODE, 1, GUIDED, collect_s=0.3)
    assert [a.result for a in acks] == [ml.MAV_RESULT_ACCEPTED]  # one ack, unlike PX4
    c.mav.set_mode_send(1, ml.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED)
    assert c.wait("COMMAND_ACK", lambda m: m.command == ml.MAVLINK_MSG_ID_SET_MODE).result == 0
    assert c.ack(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == ml.MAV_RESULT_FAILED  # disarmed
    assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
    assert c.ack(ml.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == ml.MAV_RESULT_ACCEPTED
    c.wait("LOCAL_POSITION_NED", lambda m: m.z < -1.9, timeout_s=5)
    c.drain(0.3)

    # GUID_OPTIONS = 0: thrust is a climb-rate request; 0.5 holds, 0.8 climbs 1.5 m/s
    hold = _stream_targets(c, LEVEL, 0.5, 1.0)
    assert abs(_vz_up(hold[len(hold) // 2:])) < 0.1
    climb = _stream_targets(c, LEVEL, 0.8, 1.5)
    assert _vz_up(climb[len(climb) // 2:]) == pytest.approx(1.5, abs=0.15)
    _stream_targets(c, LEVEL, 0.5, 1.0)

    # GUID_OPTIONS = 8: thrust is thrust; MOT_THST_HOVER holds (nominal mass), more accelerates
    assert c.param_set("GUID_OPTIONS", 8.0, ml.MAV_PARAM_TYPE_INT32).param_value == 8.0
    level = _stream_targets(c, LEVEL, 0.39, 1.0)
    assert abs(_vz_up(level[len(level) // 2:])) < 0.15
    up = _stream_targets(c, LEVEL, 0.39 * 1.2, 0.8)
    assert up[-1].vz < -0.8  # accelerating upwards at ~0.2 g
    assert c.param_set("GUID_OPTIONS", 0.0, ml.MAV_PARAM_TYPE_INT32).param_value == 0.0
    _stream_targets(c, LEVEL, 0.5, 1.0)

    # a quaternion 10 % off unit length is ignored; the unit one is flown
    tilted = quat_from_euler_ned(0.2, 0.0, 0.0)
    _stream_targets(c, [1.1 * v for v in tilted], 0.5, 0.6)
    assert abs(c.wait("ATTITUDE").roll) < 0.03
    _stream_targets(c, tilted, 0.5, 0.8)
    att = c.wait("ATTITUDE")
    assert att.roll == pytest.approx(0.2, abs=0.03)
    drifting = c.wait("LOCAL_POSITION_NED")
    assert drifting.vy > 0.8  # right roll accelerates east

    # throttle ignored (type_mask 0x47): guided re-initialises and brakes to a position hold
    c.attitude_target(tilted, 0.5, type_mask=0x47)
    t_reinit = c.sim_time_s()
    c.wait_sim(t_reinit + 4.0)
    braked = c.wait("LOCAL_POSITION_NED")
    assert math.hypot(braked.vx, braked.vy) < 0.3

    # GUID_TIMEOUT: level and hold height, horizontal velocity uncontrolled (drifts)
    assert c.param_set("GUID_TIMEOUT", 1.0, 9).param_value == pytest.approx(1.0)
    _stream_targets(c, tilted, 0.5, 0.8)
    t_last = c.sim_time_s()
    z_last = c.wait("LOCAL_POSITION_NED").z
    c.wait_sim(t_last + 0.7)
    assert c.wait("ATTITUDE").roll == pytest.approx(0.2, abs=0.05)  # not yet timed out
    c.wait_sim(t_last + 2.0)
    att = c.wait("ATTITUDE")
    pos = c.wait("LOCAL_POSITION_NED")
    assert abs(att.roll) < 0.03 and abs(att.pitch) < 0.03
    assert abs(pos.z - z_last) < 0.3
    assert pos.vy > 0.5  # still drifting east: no horizontal position hold
    hb = c.wait("HEARTBEAT")
    assert hb.custom_mode == GUIDED  # the mode stays GUIDED

    # LAND: descends, disarms by itself about 2 s after touchdown
    assert c.ack(ml.MAV_CMD_NAV_LAND) == ml.MAV_RESULT_ACCEPTED
    c.wait("HEARTBEAT", lambda m: m.custom_mode == LAND)
    c.wait("LOCAL_POSITION_NED", lambda m: m.z > -0.05, timeout_s=10)
    t_touch = c.sim_time_s()
    c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s=5)
    assert c.sim_time_s() - t_touch == pytest.approx(2.0, abs=0.5)
    time.sleep(0.05)
