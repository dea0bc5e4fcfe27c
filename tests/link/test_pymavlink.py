"""pymavlink backend over real UDP and TCP sockets on 127.0.0.1, against a scripted vehicle
(`sitl_mock/echo_vehicle.py`) running in its own process."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import subprocess
import sys
import time

import pytest
from conftest_mock import ECHO_VEHICLE_ARGS
from pymavlink import mavutil

from asmc_offboard.errors import CommandRejected, LinkTimeout
from asmc_offboard.link import AutopilotKind, FlightMode, LandedState, Link
from asmc_offboard.link.loopback import free_port, loopback_urls

pytestmark = [pytest.mark.timeout(60), pytest.mark.e2e]


class Vehicle:
    """An echo vehicle subprocess; `stop()` returns its JSON report."""

    def __init__(self, autopilot: str, transport: str, *extra: str) -> None:
        peer, self.url = loopback_urls(transport)
        self.proc = subprocess.Popen(
            [
                sys.executable,
                *ECHO_VEHICLE_ARGS,
                "--autopilot",
                autopilot,
                "--connect",
                peer,
                "--duration",
                "25",
                "--heartbeat-hz",
                "10",
                *extra,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    def stop(self) -> dict:
        if self.proc.poll() is None:
            self.proc.terminate()
        out, err = self.proc.communicate(timeout=5)
        for line in out.splitlines():
            if line.startswith("REPORT "):
                return json.loads(line[7:])
        raise AssertionError(f"vehicle printed no report; stderr: {err[-2000:]}")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate(timeout=5)


@contextlib.contextmanager
def vehicle(autopilot: str, transport: str, *extra: str):
    v = Vehicle(autopilot, transport, *extra)
    try:
        yield v
    finally:
        v.kill()


async def stream(link: Link, seconds: float, rate_hz: float = 50.0) -> int:
    n, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
        n += 1
        await asyncio.sleep(1.0 / rate_hz)
    return n


async def test_that_px4_over_udp_is_detected_and_its_telemetry_arrives_in_enu(tmp_path):
    with vehicle("px4", "udp", "--garbage-hz", "20", "--nonsense") as v:
        tlog = tmp_path / "px4.tlog"
        link = await Link.connect(v.url, timeout_s=5.0, tlog_path=str(tlog))
        try:
            assert link.autopilot is AutopilotKind.PX4
            assert (link.target_system, link.target_component) == (1, 1)
            await link.request_telemetry(rate_hz=50.0)
            first = await link.next_telemetry(timeout_s=1.0)
            tel = await link.next_telemetry(timeout_s=1.0)
            assert tel.sample_index > first.sample_index
            # echo vehicle: pos NED (1,2,-3), vel NED (.1,.2,-.3), euler NED (.1,-.2,.3), FRD rates
            assert tel.pos_enu_m == pytest.approx((2.0, 1.0, 3.0))
            assert tel.vel_enu_m_s == pytest.approx((0.2, 0.1, 0.3), abs=1e-6)
            assert tel.euler_rad == pytest.approx((0.1, 0.2, math.pi / 2 - 0.3), abs=1e-6)
            assert tel.body_rates_flu_rad_s == pytest.approx((0.01, -0.02, -0.03), abs=1e-6)
            assert tel.mode is FlightMode.HOLD and not tel.armed
            assert 0.0 < tel.time_boot_s < 30.0
            assert link.telemetry_age_s() < 0.5 and link.heartbeat_age_s() < 0.5
            await asyncio.sleep(1.2)  # let garbage and a 1 Hz companion heartbeat accumulate
            stats = link.stats()
            assert stats.rx_bad >= 10  # ~20 junk bursts + 40 NaN/zero-q messages/s, all dropped
            for _ in range(20):  # no NaN or zero-quaternion sample ever comes out
                tel = await link.next_telemetry(timeout_s=1.0)
                assert tel.pos_enu_m == pytest.approx((2.0, 1.0, 3.0))
                assert sum(c * c for c in tel.quat_enu_flu) == pytest.approx(1.0)
            # 2 x 50 Hz telemetry + heartbeats (≈ 110 /s idle); the lower bound tells "the
            # requested rate" from the echo vehicle's unrequested 4 Hz even when it lags
            assert 30.0 < stats.rx_rate_hz < 400.0
            assert stats.telemetry_samples >= 40
            assert link.latest_telemetry().landed_state is LandedState.ON_GROUND
        finally:
            await link.close()
        report = v.stop()
    assert report["companion_heartbeats"] >= 2  # one on detection, one per second
    conn = mavutil.mavlink_connection(str(tlog))
    kinds: dict[str, int] = {}
    while (m := conn.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds["LOCAL_POSITION_NED"] >= 40 and kinds["COMMAND_LONG"] >= 4  # rx and tx
    assert kinds["HEARTBEAT"] >= 10


async def test_that_px4_params_modes_and_arming_follow_the_wire_protocol():
    with vehicle("px4", "udp") as v:
        link = await Link.connect(v.url, timeout_s=5.0, autopilot="px4")
        try:
            assert await link.get_param("MPC_THR_HOVER") == pytest.approx(0.5)
            assert await link.get_param("SYS_AUTOSTART") == 10040  # byte-wise INT32
            assert await link.set_param("COM_OBL_RC_ACT", 4) == 4
            await link.set_mode(FlightMode.OFFBOARD)  # acked twice: the duplicate is tolerated
            await asyncio.sleep(0.1)
            assert link.duplicate_acks >= 1
            # like real PX4: arming is refused until setpoints have streamed for ~1 s
            with pytest.raises(CommandRejected, match="TEMPORARILY_REJECTED") as info:
                await link.arm(timeout_s=1.0)
            assert info.value.result == 1 and info.value.command == 400
            await stream(link, 1.2)
            arm_task = asyncio.ensure_future(link.arm(timeout_s=2.0))
            while not arm_task.done():  # keep the stream alive while arming
                await link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
                await asyncio.sleep(0.02)
            await arm_task
            assert link.is_armed() is True
            await link.disarm()
            assert link.is_armed() is False
        finally:
            await link.close()
        report = v.stop()
    assert report["params"]["COM_OBL_RC_ACT"] == 4
    assert report["custom_mode"] == 6 << 16  # OFFBOARD
    assert report["armed"] is False
    # attitude setpoints: type_mask 7, identity ENU/FLU = facing east = NED yaw +90°
    assert report["type_masks"] == {"7": report["setpoints"]}
    assert report["last_setpoint"]["q"] == pytest.approx(
        [math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)], abs=1e-6
    )
    assert report["last_setpoint"]["thrust"] == pytest.approx(0.5)


async def test_that_ardupilot_over_tcp_is_detected_with_float_params_and_copter_modes():
    with vehicle("ardupilot", "tcp") as v:
        link = await Link.connect(v.url, timeout_s=5.0)
        try:
            assert link.autopilot is AutopilotKind.ARDUPILOT
            assert await link.get_param("GUID_OPTIONS") == 0
            assert await link.set_param("GUID_OPTIONS", 8) == 8
            assert await link.get_param("MOT_THST_HOVER") == pytest.approx(0.39, abs=1e-6)
            await link.set_mode(FlightMode.GUIDED)
            await link.arm()
            assert link.is_armed() and link.current_mode() is FlightMode.GUIDED
            await link.send_rates_target((0.1, 0.2, -0.3), 0.6)
            await asyncio.sleep(0.1)
            with pytest.raises(ValueError, match="no flight mode OFFBOARD"):
                await link.set_mode(FlightMode.OFFBOARD)
            with pytest.raises(ValueError, match=r"thrust_norm must be in \[0, 1\]"):
                await link.send_rates_target((0.0, 0.0, 0.0), 1.5)
            with pytest.raises(ValueError, match="finite"):
                await link.send_attitude_target((math.nan, 0.0, 0.0, 0.0), 0.5)
        finally:
            await link.close()
        report = v.stop()
    assert report["params"]["GUID_OPTIONS"] == 8
    assert report["custom_mode"] == 4 and report["armed"] is True
    # rates setpoint: type_mask 128, FLU (p, q, r) -> FRD (p, -q, -r)
    assert report["last_setpoint"]["type_mask"] == 128
    assert report["last_setpoint"]["rates"] == pytest.approx([0.1, -0.2, 0.3], abs=1e-6)
    assert report["last_setpoint"]["thrust"] == pytest.approx(0.6)


async def test_that_rejections_and_silence_raise_typed_errors():
    with vehicle(
        "ardupilot",
        "udp",
        "--reject-command",
        "400:4",
        "--ignore-command",
        "176",
        "--silent-after",
        "3.0",
    ) as v:
        link = await Link.connect(v.url, timeout_s=5.0)
        try:
            with pytest.raises(CommandRejected, match="MAV_RESULT_FAILED") as info:
                await link.arm()
            assert info.value.result_name == "MAV_RESULT_FAILED"
            t0 = time.monotonic()
            with pytest.raises(LinkTimeout, match="no COMMAND_ACK for command 176"):
                await link.set_mode(FlightMode.GUIDED, timeout_s=0.4)
            # the 0.4 s timeout given, not the 3 s default: 0.40 s idle, < 2.5 s loaded
            assert 0.35 < time.monotonic() - t0 < 2.5
            with pytest.raises(LinkTimeout, match="no PARAM_VALUE for NOPE_PARAM"):
                await link.get_param("NOPE_PARAM", timeout_s=0.3)
            with pytest.raises(LinkTimeout, match="no position"):
                await link.next_telemetry(timeout_s=0.2)  # telemetry never requested
            await link.request_telemetry(rate_hz=50.0)
            await link.next_telemetry(timeout_s=1.0)
            # the vehicle falls silent at t = 3 s: the link notices by measurement
            with pytest.raises(LinkTimeout, match="no new position"):
                while True:
                    await link.next_telemetry(timeout_s=0.3)
            assert link.telemetry_age_s() >= 0.3 and link.heartbeat_age_s() >= 0.2
        finally:
            await link.close()


async def test_that_connect_times_out_without_a_vehicle_and_checks_the_autopilot():
    port = free_port()
    t0 = time.monotonic()
    with pytest.raises(LinkTimeout, match="no autopilot HEARTBEAT"):
        await Link.connect(f"udpin:127.0.0.1:{port}", timeout_s=0.5)
    assert time.monotonic() - t0 < 3.0      # the 0.5 s given (0.5 s idle), not 15 s
    with pytest.raises(ValueError, match="positive"):
        await Link.connect(f"udpin:127.0.0.1:{port}", timeout_s=0)
    with vehicle("px4", "udp") as v:
        with pytest.raises(ValueError, match="expected a ardupilot autopilot"):
            await Link.connect(v.url, timeout_s=5.0, autopilot=AutopilotKind.ARDUPILOT)


async def test_that_the_companion_heartbeat_stops_while_unhealthy():
    with vehicle("px4", "udp") as v:
        link = await Link.connect(v.url, timeout_s=5.0, healthy=True)
        try:
            await asyncio.sleep(0.2)
            link.set_healthy(False)
            await asyncio.sleep(1.4)  # would be 1-2 more heartbeats if healthy
        finally:
            await link.close()
        report = v.stop()
    assert report["companion_heartbeats"] == 1  # only the one sent on detection


PTY_VEHICLE = r"""
import os, sys, time
from pymavlink.dialects.v20 import ardupilotmega as m2
fd, seconds = int(sys.argv[1]), float(sys.argv[2])
class Out:
    def write(self, buf):
        os.write(fd, buf)
mav = m2.MAVLink(Out(), srcSystem=1, srcComponent=1)
parser = m2.MAVLink(None)
parser.robust_parsing = True
os.set_blocking(fd, False)
companion, end = 0, time.monotonic() + seconds
while time.monotonic() < end:
    mav.heartbeat_send(2, 3, 1, 4, 4)  # QUADROTOR, ARDUPILOTMEGA, custom mode 4 = GUIDED
    until = time.monotonic() + 0.1
    while time.monotonic() < until:
        try:
            data = os.read(fd, 4096)
        except (BlockingIOError, OSError):
            data = b""
        for m in parser.parse_buffer(data) or []:
            if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191 and m.type == 18:
                companion += 1
        time.sleep(0.01)
print("COMPANION", companion, flush=True)
"""


async def test_that_a_serial_device_url_connects_through_pyserial():
    import os
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    device = os.ttyname(slave)
    proc = subprocess.Popen(
        [sys.executable, "-c", PTY_VEHICLE, str(master), "1.5"],
        pass_fds=(master,),
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        link = await Link.connect(f"{device},921600", timeout_s=5.0)
        try:
            assert link.autopilot is AutopilotKind.ARDUPILOT
            assert link.current_mode() is FlightMode.GUIDED
            await asyncio.sleep(0.3)
        finally:
            await link.close()
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
        os.close(master)
        os.close(slave)
    assert int(out.split("COMPANION", 1)[1]) >= 1  # our heartbeat crossed the serial line


@pytest.mark.parametrize("direction", ["udpout", "tcpin"])
async def test_that_the_link_can_also_be_the_side_that_dials_or_listens(direction):
    # udpout: we send first (the companion heartbeat at start tells the vehicle where we are);
    # tcpin: the vehicle connects to us.
    # the vehicle's usual side of each pair is ours here
    ours, theirs = loopback_urls("udp" if direction == "udpout" else "tcp")
    connect = asyncio.ensure_future(Link.connect(ours, timeout_s=8.0))
    await asyncio.sleep(0.2)  # our socket is bound / listening before the vehicle starts
    proc = subprocess.Popen(
        [
            sys.executable,
            *ECHO_VEHICLE_ARGS,
            "--autopilot",
            "ardupilot",
            "--connect",
            theirs,
            "--duration",
            "20",
            "--heartbeat-hz",
            "10",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        link = await connect
        try:
            assert link.autopilot is AutopilotKind.ARDUPILOT
            assert await link.get_param("GUID_TIMEOUT") == pytest.approx(3.0)
        finally:
            await link.close()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate(timeout=5)
