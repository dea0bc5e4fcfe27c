"""The in-process `MockVehicle` API (what the offboard CLI and tests embed): start/stop as a
context manager, several links at once, replies only to the requesting link, counters/events."""

from __future__ import annotations

import time

import pytest
from bundled_configs import bundled_mock_options
from conftest_mock import Client, free_port
from pymavlink.dialects.v20 import ardupilotmega as ml

from sitl_mock import MockVehicle

pytestmark = pytest.mark.e2e   # real UDP sockets on 127.0.0.1


def test_that_an_in_process_vehicle_serves_two_links_and_stops_cleanly():
    p1, p2 = free_port(), free_port()
    opts = bundled_mock_options(autopilot="px4", connect=(f"udpout:127.0.0.1:{p1}",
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
        # the loop wakes at least every tick (1 ms wall at speed-up 5); 0.01-0.05 s idle,
        # 2 s bounds a loaded machine and still fails a stop that waits out a long timeout
        assert time.monotonic() - t_stop < 2.0
        assert all(link.fileno() is None for link in v.links)
    finally:
        c1.close()
        c2.close()


def test_that_sim_time_runs_speedup_times_wall_time():
    # The pacing rule (sitl_mock/vehicle.py): the sim clock never runs ahead of speedup x wall
    # time since its anchor, and it is never more than REANCHOR_LAG_S (L) of wall time behind it
    # without a re-anchor (counted in `overruns`). The two reads of sim_time_s can each be up to
    # L behind, so over a window of W wall seconds with k re-anchors, whatever the load:
    #     speedup (W - (k + 1) L) - 1 tick  <=  Δsim  <=  speedup (W + L) + 1 tick.
    # With W = 3 s that is 2.0 ± 8 % (k = 0); idle, the ratio measured 2.00 with no re-anchor.
    # A vehicle paced at the wrong speed would re-anchor every 0.25 s (>= 12 times here).
    from sitl_mock.vehicle import REANCHOR_LAG_S as L
    opts = bundled_mock_options(autopilot="px4", connect=(f"udpout:127.0.0.1:{free_port()}",),
                                speedup=2.0)
    with MockVehicle(opts) as v:
        time.sleep(0.2)
        t0_wall, t0_sim, k0 = time.monotonic(), v.sim_time_s, v.overruns
        time.sleep(3.0)
        wall, sim, k = time.monotonic() - t0_wall, v.sim_time_s - t0_sim, v.overruns - k0
    tick = opts.tick_s
    assert sim <= 2.0 * (wall + L) + tick
    assert k <= 5  # re-anchors are a busy machine's; a wrongly paced vehicle makes >= 12
    assert sim >= 2.0 * (wall - (k + 1) * L) - tick
