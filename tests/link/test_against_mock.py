"""Both link backends against the bundled mock vehicle (`python -m sitl_mock`) in its own
process, over UDP (PX4 personality) and TCP (ArduPilot personality) on 127.0.0.1; and the
MAVSDK backend's own behaviour (watchdog, errors) against the echo vehicle."""

from __future__ import annotations

import asyncio
import json
import logging
import math
import subprocess
import sys
import time

import pytest
from bundled_configs import bundled_offboard
from conftest_mock import ECHO_VEHICLE_ARGS

from asmc_offboard.errors import CommandRejected, LinkTimeout
from asmc_offboard.link import AutopilotKind, FlightMode, Link, offboard_mode
from asmc_offboard.link.loopback import loopback_urls, stop_process

pytestmark = [pytest.mark.timeout(45), pytest.mark.e2e]


class Proc:
    def __init__(self, cmd: list[str]) -> None:
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def stop(self) -> str:
        return stop_process(self.proc)[0]


async def keep_streaming(link: Link, awaitable, rate_hz: float = 50.0):  # type: ignore[no-untyped-def]
    """Await a command while the setpoint stream stays alive (PX4 needs it to arm)."""
    task = asyncio.ensure_future(awaitable)
    while not task.done():
        await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.2)
        await asyncio.sleep(1.0 / rate_hz)
    return await task


CASES = [
    ("pymavlink", "px4", "udp"),
    ("pymavlink", "ardupilot", "tcp"),
    ("mavsdk", "px4", "udp"),
    ("mavsdk", "ardupilot", "tcp"),
]


@pytest.mark.parametrize("backend, autopilot, transport", CASES)
async def test_that_the_link_detects_configures_and_arms_the_mock(backend, autopilot, transport):
    if backend == "mavsdk":
        pytest.importorskip("mavsdk", reason="the MAVSDK backend is an optional extra")
    peer, url = loopback_urls(transport)
    mock = Proc(
        [
            sys.executable,
            "-m",
            "sitl_mock",
            "--autopilot",
            autopilot,
            "--ideal",  # the link's protocol, not tracking: the ideal vehicle (docs/mock.md)
            "--connect",
            peer,
            "--ready-after",
            "1",
        ]
    )
    try:
        prefix = "mavsdk+" if backend == "mavsdk" else ""
        # a MAVSDK link that flies offboard gets offboard.yaml's stall timeout, as fly gives it
        options = ({"stall_timeout_s": bundled_offboard().mavsdk_stall_timeout_s}
                   if backend == "mavsdk" else {})
        link = await Link.connect(prefix + url, timeout_s=20.0, **options)
        try:
            assert link.autopilot is AutopilotKind(autopilot)
            await link.request_telemetry(rate_hz=50.0)
            tel = await link.next_telemetry(timeout_s=10.0)
            assert tel.pos_enu_m[2] == pytest.approx(0.0, abs=0.05)  # on the ground at home
            assert abs(tel.euler_rad[0]) < 0.05 and abs(tel.euler_rad[1]) < 0.05
            assert not tel.armed
            hover = await link.get_param(
                "MPC_THR_HOVER" if autopilot == "px4" else "MOT_THST_HOVER"
            )
            assert 0.1 < hover < 0.9
            if autopilot == "ardupilot":
                assert await link.set_param("GUID_OPTIONS", 8) == 8
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.2:  # stream before asking for offboard (docs/mavlink.md)
                await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.2)
                await asyncio.sleep(0.02)
            await keep_streaming(link, link.set_mode(offboard_mode(link.autopilot)))
            await keep_streaming(link, link.arm(timeout_s=5.0))
            assert link.is_armed() and link.current_mode() is offboard_mode(link.autopilot)
            # the telemetry keeps flowing at about the requested rate, on the vehicle's clock
            first = await link.next_telemetry(timeout_s=1.0)
            for _ in range(10):
                last = await link.next_telemetry(timeout_s=1.0)
            assert 0.1 < last.time_boot_s - first.time_boot_s < 0.5  # 10 samples at 50 Hz
            assert link.telemetry_age_s() < 0.5 and link.heartbeat_age_s() < 1.5
            await keep_streaming(link, link.set_mode(FlightMode.LAND))
        finally:
            await link.close()
    finally:
        out = mock.stop()
    counters = json.loads(out.strip().splitlines()[-1])
    assert counters["messages_received"] > 50 and counters["decode_errors"] == 0


async def test_that_the_mavsdk_watchdog_stops_offboard_when_the_loop_stalls_or_is_unhealthy(
        tmp_path, caplog):
    pytest.importorskip("mavsdk", reason="the MAVSDK backend is an optional extra")
    peer, url = loopback_urls("udp")
    echo = Proc(
        [
            sys.executable,
            *ECHO_VEHICLE_ARGS,
            "--autopilot",
            "px4",
            "--connect",
            peer,
            "--heartbeat-hz",
            "10",
            "--duration",
            "30",
            "--reject-command",
            "400:4",
        ]
    )
    try:
        tlog = tmp_path / "mavsdk.tlog"
        link = await Link.connect(
            "mavsdk+" + url, timeout_s=10.0, tlog_path=str(tlog), stall_timeout_s=0.3
        )
        try:
            assert link.autopilot is AutopilotKind.PX4
            assert await link.get_param("SYS_AUTOSTART") == 10040
            assert await link.get_param("MPC_THR_HOVER") == pytest.approx(0.5)
            with pytest.raises(CommandRejected, match="needs a live setpoint stream"):
                await link.set_mode(FlightMode.OFFBOARD)
            with pytest.raises(CommandRejected, match="MAV_RESULT_FAILED"):
                await link.arm()
            with pytest.raises(LinkTimeout, match="no PARAM_VALUE for NOPE"):
                await link.get_param("NOPE", timeout_s=0.5)
            await keep_streaming(link, asyncio.sleep(0.5))
            await keep_streaming(link, link.set_mode(FlightMode.OFFBOARD))
            assert link.current_mode() is FlightMode.OFFBOARD and link.watchdog_trips == 0
            await keep_streaming(link, asyncio.sleep(0.5))
            assert link.watchdog_trips == 0  # a live loop is left alone
            t_stall = time.monotonic()
            ok = await link._tel.wait_heartbeat_where(lambda t: t.mode is FlightMode.HOLD, 2.0)
            assert ok and link.watchdog_trips == 1
            # 0.3 s stall + the watchdog's period + the Offboard.stop round trip: 0.4-0.5 s idle;
            # 1.5 s bounds it on a loaded 2-core machine and still fails a watchdog gone slow
            assert time.monotonic() - t_stall < 1.5
            # the unhealthy trigger: a live stream, but the controller reports itself unhealthy
            await keep_streaming(link, asyncio.sleep(0.3))
            await keep_streaming(link, link.set_mode(FlightMode.OFFBOARD))
            assert link.current_mode() is FlightMode.OFFBOARD
            await keep_streaming(link, asyncio.sleep(0.5))
            assert link.watchdog_trips == 1            # streaming and healthy: left alone
            caplog.set_level(logging.WARNING)
            before = len(caplog.records)
            link.set_healthy(False)
            ok = await keep_streaming(link, link._tel.wait_heartbeat_where(
                lambda t: t.mode is FlightMode.HOLD, 3.0))
            assert ok and link.watchdog_trips == 2
            why = [r.getMessage() for r in caplog.records[before:]]
            assert "stopping MAVSDK offboard: unhealthy" in why      # not a stall: it streamed
            assert "stopping MAVSDK offboard: control loop stalled" not in why
            link.set_healthy(True)
            await link.send_rates_target((0.0, 0.1, 0.0), 0.4)
            with pytest.raises(ValueError, match="thrust_norm"):
                await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), math.nan)
        finally:
            await link.close()
    finally:
        out = echo.stop()
    report = json.loads(out.split("REPORT ", 1)[1])
    assert report["custom_mode"] == (4 << 16 | 3 << 24)  # AUTO.LOITER (Hold) after the trip
    assert report["companion_heartbeats"] >= 2
    assert report["last_setpoint"]["type_mask"] == 128  # rates + thrust
    assert report["last_setpoint"]["rates"] == pytest.approx([0.0, -0.1, 0.0], abs=1e-5)
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(tlog))
    kinds: set[str] = set()
    while (m := conn.recv_match()) is not None:
        kinds.add(m.get_type())
    assert {"HEARTBEAT", "PARAM_VALUE", "COMMAND_ACK"} <= kinds
