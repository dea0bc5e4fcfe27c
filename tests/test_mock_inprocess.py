"""The in-process `MockVehicle` API (what the offboard CLI and tests embed): start/stop as a
context manager, several links at once, replies only to the requesting link, counters/events."""

from __future__ import annotations

import time

import pytest
from conftest_mock import Client, free_port
from pymavlink.dialects.v20 import ardupilotmega as ml

from sitl_mock import MockOptions, MockVehicle


def test_that_an_in_process_vehicle_serves_two_links_and_stops_cleanly():
    p1, p2 = free_port(), free_port()
    opts = MockOptions(autopilot="px4", connect=(f"udpout:127.0.0.1:{p1}",
                                                 f"udpout:127.0.0.1:{p2}"),
                       speedup=5, ready_after_s=0.2)
    c1, c2 = Client(f"udpin:127.0.0.1:{p1}"), Client(f"udpin:127.0.0.1:{p2}")
    try:
        with MockVehicle(opts) as v:
            assert c1.hello().autopilot == ml.MAV_AUTOPILOT_PX4
            assert c2.hello().autopilot == ml.MAV_AUTOPILOT_PX4
            c2.drain(0.1)
            assert c1.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
            seen2 = c2.drain(0.3)
            assert not [m for m in seen2 if m.get_type() == "COMMAND_ACK"]  # reply to link 1 only
            assert any(m.get_type() == "HEARTBEAT" and m.base_mode & 128 for m in seen2)
            assert v.ap.armed
            assert any(e.text == "armed (command)" for e in v.events())
            counters = v.counters()
            assert counters["messages_accepted"] >= 1 and counters["dropped_total"] == 0
            assert v.sim_time_s > 0.2
            t_stop = time.monotonic()
        assert time.monotonic() - t_stop < 1.0
        assert all(link.fileno() is None for link in v.links)
    finally:
        c1.close()
        c2.close()


def test_that_sim_time_runs_speedup_times_wall_time():
    opts = MockOptions(autopilot="px4", connect=(f"udpout:127.0.0.1:{free_port()}",),
                       speedup=2.0)
    with MockVehicle(opts) as v:
        time.sleep(0.2)
        t0_wall, t0_sim = time.monotonic(), v.sim_time_s
        time.sleep(1.0)
        ratio = (v.sim_time_s - t0_sim) / (time.monotonic() - t0_wall)
    assert ratio == pytest.approx(2.0, rel=0.1)
    assert v.overruns == 0
