"""Both backends against the mock in its own process: every autopilot HEARTBEAT reaches the
vehicle-state listener as it is handled, STATUSTEXTs are kept for a takeover's cause, and once
the link relinquishes the vehicle no setpoint and no command leaves it (link/shared.py)."""

from __future__ import annotations

import asyncio
import math
import subprocess
import sys
import time

import pytest

from asmc_offboard.errors import ControlRelinquished
from asmc_offboard.link import AutopilotKind, FlightMode, Link
from asmc_offboard.link.loopback import loopback_urls, stop_process

pytestmark = [pytest.mark.timeout(60), pytest.mark.e2e]
SET_ATTITUDE_TARGET = "SET_ATTITUDE_TARGET"


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
async def test_that_a_relinquished_link_sends_nothing_but_still_hears_the_vehicle(
        tmp_path, backend):
    if backend == "mavsdk":
        pytest.importorskip("mavsdk", reason="the MAVSDK backend is an optional extra")
    peer, url = loopback_urls("udp")
    mock = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--autopilot", "px4", "--ideal",
                             "--connect", peer, "--ready-after", "1", "--speedup", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    tlog = tmp_path / "link.tlog"
    try:
        prefix = "mavsdk+" if backend == "mavsdk" else ""
        link = await Link.connect(prefix + url, timeout_s=20.0, tlog_path=str(tlog))
        seen = []
        try:
            link.on_vehicle_state(seen.append)
            await link.request_telemetry(rate_hz=50.0)
            deadline = time.monotonic() + 10.0
            while len(seen) < 2 and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            assert len(seen) >= 2 and seen[-1].index > seen[0].index
            assert seen[-1].mode is FlightMode.POSITION and not seen[-1].armed
            assert math.isfinite(seen[-1].received_monotonic_s)
            await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.1)   # still ours: sent
            assert link.relinquished is None
            link.relinquish("someone else flies it")
            link.relinquish("a second reason is not kept")
            assert link.relinquished == "someone else flies it"
            t_relinquished = time.time()
            for _ in range(5):
                await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.1)
                await link.send_rates_target((0.0, 0.0, 0.0), 0.1)
            assert link.stats().setpoints_withheld == 10
            with pytest.raises(ControlRelinquished):
                await link.set_mode(FlightMode.HOLD)
            with pytest.raises(ControlRelinquished):
                await link.arm()
            with pytest.raises(ControlRelinquished):
                await link.disarm()
            with pytest.raises(ControlRelinquished):
                await link.command_long(511, (31, 1e6))
            with pytest.raises(ControlRelinquished):
                await link.set_param("COM_OF_LOSS_T", 2.0)
            # the vehicle is still heard: telemetry, heartbeats and parameter reads
            n = len(seen)
            await link.next_telemetry(timeout_s=2.0)
            assert await link.get_param("MPC_THR_HOVER") == pytest.approx(0.5)
            deadline = time.monotonic() + 5.0
            while len(seen) == n and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            assert len(seen) > n
            link.on_vehicle_state(None)
        finally:
            await link.close()
    finally:
        stop_process(mock)
    if backend == "pymavlink":   # the wire: no setpoint after the relinquish
        from pymavlink import mavutil
        conn = mavutil.mavlink_connection(str(tlog))
        sent = []
        while (m := conn.recv_match()) is not None:
            if m.get_type() == SET_ATTITUDE_TARGET:
                sent.append(m._timestamp)
        assert sent and max(sent) < t_relinquished


async def test_that_the_autopilots_statustexts_are_kept_with_their_arrival_time():
    peer, url = loopback_urls("tcp")
    mock = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--autopilot", "ardupilot",
                             "--ideal", "--connect", peer, "--speedup", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        link = None
        deadline = time.monotonic() + 20.0
        while link is None:
            try:
                link = await Link.connect(url, timeout_s=20.0)
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.2)
        try:
            assert link.autopilot is AutopilotKind.ARDUPILOT
            t0 = time.monotonic()
            deadline = t0 + 10.0
            while not any("Ready" in t.text for t in link.statustexts()) and \
                    time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            ready = [t for t in link.statustexts() if "ArduPilot Ready" in t.text]
            assert ready and ready[0].severity == 6   # MAV_SEVERITY_INFO
            assert link.statustexts(since_monotonic_s=time.monotonic() + 1.0) == []
        finally:
            await link.close()
    finally:
        stop_process(mock)
