"""Helpers for the sitl_mock tests: free ports, the mock in its own process, a pymavlink client,
a personality on a simulated vehicle without sockets.

Imported by tests/mock/ (pytest puts tests/ on sys.path). Everything binds 127.0.0.1
only, every wait is bounded, and the subprocess is always killed on exit.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.link.loopback import free_port, stop_process  # noqa: F401 - tests import free_port from here

REPO = Path(__file__).resolve().parent.parent
# the scripted vehicle (sitl_mock/echo_vehicle.py): argv after the interpreter
ECHO_VEHICLE_ARGS = ("-P", "-m", "sitl_mock.echo_vehicle")
GCS_SYSID, GCS_COMPID = 245, 190


class MockProcess:
    """`python -m sitl_mock ...` as a subprocess; `stop()` terminates it and returns its summary."""

    def __init__(self, args: list[str]) -> None:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        self.proc = subprocess.Popen([sys.executable, "-m", "sitl_mock", *args], cwd=REPO,
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        self.summary: dict | None = None

    def stop(self, timeout_s: float = 10.0) -> dict:
        out, err = stop_process(self.proc, timeout_s)
        lines = [ln for ln in out.decode().splitlines() if ln.startswith("{")]
        self.summary = json.loads(lines[-1]) if lines else {}
        self.stderr = err.decode()
        return self.summary


@contextmanager
def mock_process(args: list[str]):
    mp = MockProcess(args)
    try:
        yield mp
    except BaseException:
        died = mp.proc.poll()
        mp.stop()
        if died is not None:  # the mock itself failed: show why
            print(f"sitl-mock exited with {died}; stderr:\n{mp.stderr[-4000:]}")
        raise
    finally:
        if mp.proc.poll() is None or mp.summary is None:
            mp.stop()


class Client:
    """A small pymavlink GCS/companion: MAVLink 2, sysid 245, with bounded waits."""

    def __init__(self, conn: str, signing_key: bytes | None = None) -> None:
        deadline = time.monotonic() + 10.0
        while True:
            try:
                self.m = mavutil.mavlink_connection(conn, source_system=GCS_SYSID,
                                                    source_component=GCS_COMPID,
                                                    dialect="ardupilotmega", retries=0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        sock = getattr(self.m, "port", None)
        if isinstance(sock, socket.socket):  # room for bursts at high --speedup
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        # force MAVLink 2 (pymavlink picks v1 unless MAVLINK20 is set in the environment)
        # (and stop mavutil's auto-switch, which would replace this object and set MAVLINK20
        # in os.environ for the whole test process)
        self.m.first_byte = False
        self.m.WIRE_PROTOCOL_VERSION = "2.0"
        self.m.mav = ml.MAVLink(self.m, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.m.mav.robust_parsing = True
        if signing_key is not None:
            self.m.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.m.mav
        self.last_boot_ms = 0
        self.statustexts: list[str] = []

    def close(self) -> None:
        self.m.close()

    def recv(self, timeout_s: float = 1.0):
        m = self.m.recv_match(blocking=True, timeout=timeout_s)
        if m is not None:
            tb = getattr(m, "time_boot_ms", None)
            if tb is not None and m.get_srcComponent() == 1:
                self.last_boot_ms = tb
            if m.get_type() == "STATUSTEXT":
                self.statustexts.append(m.text)
        return m

    def wait(self, mtype: str | tuple[str, ...], cond=None, timeout_s: float = 5.0):
        """The next message of type(s) ``mtype`` for which ``cond(msg)`` holds; AssertionError on timeout."""
        types = (mtype,) if isinstance(mtype, str) else mtype
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = self.recv(min(0.2, max(0.01, deadline - time.monotonic())))
            if m is not None and m.get_type() in types and (cond is None or cond(m)):
                return m
        raise AssertionError(f"no {types} within {timeout_s} s")

    def drain(self, duration_s: float) -> list:
        out = []
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            m = self.recv(0.05)
            if m is not None:
                out.append(m)
        return out

    def hello(self, timeout_s: float = 10.0):
        """Send heartbeats until the vehicle's HEARTBEAT arrives (opens udpin/tcpin peers)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.mav.heartbeat_send(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            m = self.m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3)
            if m is not None and m.get_srcComponent() == 1:
                return m
        raise AssertionError("no HEARTBEAT from the mock")

    def command(self, cmd: int, *params: float, timeout_s: float = 2.0, collect_s: float = 0.0):
        """Send COMMAND_LONG; return the list of COMMAND_ACKs for it (first within timeout)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, cmd, 0, *p)
        acks = [self.wait("COMMAND_ACK", lambda m: m.command == cmd, timeout_s)]
        end = time.monotonic() + collect_s
        while time.monotonic() < end:
            m = self.recv(0.05)
            if m is not None and m.get_type() == "COMMAND_ACK" and m.command == cmd:
                acks.append(m)
        return acks

    def ack(self, cmd: int, *params: float, timeout_s: float = 2.0) -> int:
        return self.command(cmd, *params, timeout_s=timeout_s)[0].result

    def sim_time_s(self) -> float:
        """The vehicle's sim time, from the freshest time_boot_ms seen (refreshes first)."""
        self.wait(("ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME"), timeout_s=3.0)
        return self.last_boot_ms / 1000.0

    def wait_sim(self, t_s: float, timeout_s: float = 30.0) -> None:
        """Consume messages until the vehicle's sim time passes ``t_s``."""
        self.wait(("ATTITUDE", "GLOBAL_POSITION_INT", "SYSTEM_TIME"),
                  lambda m: m.time_boot_ms / 1000.0 >= t_s, timeout_s)

    def param_read(self, name: str, timeout_s: float = 2.0):
        self.mav.param_request_read_send(1, 1, name.encode(), -1)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout_s)

    def param_set(self, name: str, wire_value: float, param_type: int, timeout_s: float = 2.0):
        self.mav.param_set_send(1, 1, name.encode(), wire_value, param_type)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, timeout_s)

    def trim_px4_streams(self, attitude_hz: float = 20.0) -> None:
        """Fewer default streams, so this Python client keeps up at high --speedup under load."""
        for msg_id in (ml.MAVLINK_MSG_ID_ODOMETRY, ml.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                       ml.MAVLINK_MSG_ID_ATTITUDE_TARGET):
            assert self.ack(ml.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1) == 0
        assert self.set_rate(ml.MAVLINK_MSG_ID_ATTITUDE, attitude_hz) == 0

    def set_rate(self, msg_id: int, hz: float) -> int:
        return self.ack(ml.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / hz)

    def attitude_target(self, q=(1.0, 0.0, 0.0, 0.0), thrust: float = 0.5, type_mask: int = 7,
                        rates=(0.0, 0.0, 0.0)) -> None:
        self.mav.set_attitude_target_send(0, 1, 1, type_mask, list(q), *rates, thrust)

    def banner_counters(self, timeout_s: float = 3.0) -> dict[str, int]:
        """Ask DO_SEND_BANNER and parse the mock's counter STATUSTEXTs."""
        self.statustexts.clear()
        self.command(ml.MAV_CMD_DO_SEND_BANNER)
        deadline = time.monotonic() + timeout_s
        out: dict[str, int] = {}
        while time.monotonic() < deadline and len(out) < 9:
            self.recv(0.1)
            for text in self.statustexts:
                if text.startswith("mock "):
                    for tok in text.split()[2:]:
                        k, _, v = tok.partition("=")
                        out[k] = int(v)
        return out


def autopilot_on_sim(cls, ready_after_s: float = 0.0, profile=None):
    """(a personality ``cls`` (Px4Autopilot, CopterAutopilot) on a fresh ideal VehicleSim, the
    sim): no sockets and no clock; the caller steps both tick by tick."""
    from bundled_configs import bundled_controller, bundled_vehicle

    from asmc_offboard.sim.vehicle_sim import VehicleSim

    vehicle = bundled_vehicle()
    sim = VehicleSim(vehicle, bundled_controller(), profile=profile)
    return cls(sim, vehicle, cls.make_params(), ready_after_s), sim


def quat_from_euler_ned(roll: float, pitch: float, yaw: float) -> list[float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def px4_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)
