"""MAVSDK-Python 4 (its bundled C++ core: a client nobody here wrote) against the mock in its own
process: telemetry and health, arm, takeoff with `action`, offboard attitude climb, land.

PX4: over UDP the way PX4 SITL's offboard link works (the vehicle sends to the client's port).
ArduPilot: over TCP like SITL's serial0; ArduPilot streams nothing until asked, and MAVSDK does
not ask for SYS_STATUS by itself, so the test requests the streams with MAVSDK's own
`mavlink_direct` plugin (SET_MESSAGE_INTERVAL), as a MAVSDK user of a real Copter would.
"""

from __future__ import annotations

import asyncio
import json
import socket

import numpy as np
import pytest
from conftest_mock import free_port, mock_process

mavsdk = pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mavlink_direct import MavlinkMessage
from mavsdk.plugins.offboard import Attitude
from mavsdk.plugins.telemetry import FlightMode

pytestmark = pytest.mark.e2e

# SYS_STATUS, EXTENDED_SYS_STATE, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE, GPS_RAW_INT
COPTER_STREAMS_HZ = ((1, 5.0), (245, 5.0), (33, 20.0), (32, 20.0), (30, 20.0), (24, 2.0))


async def _first(agen, cond, timeout_s: float):
    """The first item of an async generator satisfying cond, within timeout_s."""
    async def _run():
        async for item in agen:
            if cond(item):
                return item
    return await asyncio.wait_for(_run(), timeout_s)


async def _request_copter_streams(system) -> None:
    md = MavlinkDirectAsync(system)
    for msg_id, hz in COPTER_STREAMS_HZ:
        fields = {"target_system": 1, "target_component": 1, "command": 511, "confirmation": 0,
                  "param1": msg_id, "param2": 1e6 / hz, "param3": 0, "param4": 0, "param5": 0,
                  "param6": 0, "param7": 0}
        ack = await md.send_command(MavlinkMessage("COMMAND_LONG", target_system_id=1,
                                                   target_component_id=1,
                                                   fields_json=json.dumps(fields)))
        assert json.loads(ack.fields_json)["result"] == 0


async def _fly(url: str, copter: bool, thrust: float) -> dict:
    report: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as m:
        await m.add_any_connection(url)
        system = await m.first_autopilot(timeout_s=10)
        assert system is not None, "MAVSDK found no autopilot"
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        if copter:
            await _request_copter_streams(system)
        health = await _first(tel.subscribe_health(),
                              lambda h: h.is_global_position_ok and h.is_home_position_ok
                              and h.is_armable, 15)
        report["health"] = health
        pos = await _first(tel.subscribe_position(), lambda p: True, 5)
        report["home_lat_deg"] = pos.latitude_deg
        await act.set_takeoff_altitude(2.0)
        await act.arm()
        assert await _first(tel.subscribe_armed(), lambda a: a, 5)
        await act.takeoff()
        p = await _first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 1.8, 15)
        report["takeoff_alt_m"] = p.relative_altitude_m
        assert await _first(tel.subscribe_in_air(), lambda a: a, 5)
        await off.set_attitude(Attitude(0.0, 0.0, 0.0, thrust))
        await off.start()
        mode = await _first(tel.subscribe_flight_mode(), lambda f: f == FlightMode.OFFBOARD, 5)
        report["mode"] = mode
        p = await _first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 4.0, 15)
        report["offboard_alt_m"] = p.relative_altitude_m
        att = await _first(tel.subscribe_attitude_euler(), lambda a: True, 5)
        report["roll_deg"] = att.roll_deg
        vel = await _first(tel.subscribe_velocity_ned(), lambda v: True, 5)
        report["offboard_vz_down_m_s"] = vel.down_m_s
        await off.stop()
        await act.land()
        await _first(tel.subscribe_landed_state(), lambda s: s.name == "ON_GROUND", 20)
        await _first(tel.subscribe_armed(), lambda a: not a, 10)
        n = {"left": 3}   # a few more samples, so the vehicle's log has rows after the disarm

        def countdown(_):
            n["left"] -= 1
            return n["left"] <= 0
        await _first(tel.subscribe_position(), countdown, 10)
    return report


def _mock_log(path):
    """The mock's own trajectory log (the vehicle's truth, not what MAVSDK reports)."""
    import csv
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in ("t_s", "z_enu_m", "vz_enu_m_s",
                                                               "armed")}, [r["nav"] for r in rows]


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_that_mavsdk_arms_takes_off_flies_offboard_attitude_and_lands(autopilot, tmp_path):
    if autopilot == "px4":
        port = free_port()
        mock_conn, url, thrust = f"udpout:127.0.0.1:{port}", f"udpin://127.0.0.1:{port}", 0.6
    else:
        port = free_port(socket.SOCK_STREAM)
        mock_conn, url, thrust = f"tcpin:127.0.0.1:{port}", f"tcpout://127.0.0.1:{port}", 0.75
    log = tmp_path / "mock.csv"
    # MAVSDK acceptance, not tracking: the ideal vehicle (docs/mock.md)
    with mock_process(["--autopilot", autopilot, "--ideal", "--connect", mock_conn, "--speedup", "5",
                       "--log", str(log), "--log-every", "0.05"]) as mp:
        report = asyncio.run(asyncio.wait_for(_fly(url, autopilot == "ardupilot", thrust), 60))
        summary = mp.stop()
    assert report["health"].is_local_position_ok and report["health"].is_gyrometer_calibration_ok
    expected_lat = 47.397742 if autopilot == "px4" else -35.363261
    assert report["home_lat_deg"] == pytest.approx(expected_lat, abs=1e-5)
    # MAVSDK's reports agree with the vehicle's own log (the waits above only saw thresholds)
    data, nav = _mock_log(log)
    z, armed = data["z_enu_m"], data["armed"]
    assert report["takeoff_alt_m"] == pytest.approx(
        z[np.argmin(np.abs(z - report["takeoff_alt_m"]))], abs=0.05)
    # the autopilot's takeoff climbed towards the requested 2 m and offboard began right after
    # MAVSDK saw 1.8 m: the highest point of the takeoff is 1.8-2.25 m, not the 4 m of offboard
    takeoff = np.array([n == "takeoff" for n in nav])
    assert takeoff.any() and 1.8 < np.max(z[takeoff]) < 2.25
    # thrust above hover in offboard: still climbing when MAVSDK saw 4 m (NED down < 0)
    assert report["offboard_vz_down_m_s"] < -0.3
    assert np.max(z) > report["offboard_alt_m"] > 4.0
    assert abs(report["roll_deg"]) < 2.0
    # landed and disarmed by the autopilot itself, on the ground, at the end of the log
    assert armed[0] == 0 and np.max(armed) == 1 and armed[-1] == 0
    assert abs(z[-1]) < 0.05
    assert summary["dropped_total"] == 0
    assert summary["messages_accepted"] > 10
