"""Serial links through the paced pty relay (sitl_mock/pty_relay.py): the relay's pacing and
overrun, the mock vehicle on a serial device, and `fly` over the relay at 921600 and 57600 baud.

Everything here runs real ptys, threads and processes at wall-clock speed (marker e2e). The mock
runs at --speedup 1 over the relay: the relay's bandwidth is per wall second, so a faster mock
would send more bytes per second than the vehicle it imitates.
"""

from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Self

import numpy as np
import pytest
from pymavlink import mavutil

from asmc_offboard.flight.log import TLOG_NAME, read_flight_log
from asmc_offboard.link.loopback import stop_process
from sitl_mock.pty_relay import PtyRelay

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(240)]

ROOT = Path(__file__).resolve().parents[2]
MISSION = {  # ~ 9 s: a climb to 1 m, a hold, a descent
    "name": "serial-hop",
    "safety": {"geofence_enu_m": {"x": [-2, 2], "y": [-2, 2], "z": [-0.5, 3]},
               "max_tilt_deg": 30, "max_speed_m_s": 2.0, "min_altitude_m": 0.3},
    "segments": [{"kind": "takeoff", "altitude_m": 1.0, "speed_m_s": 0.5},
                 {"kind": "hold", "duration_s": 2.0},
                 {"kind": "land", "speed_m_s": 0.5}],
}


def _open_raw(path: str) -> int:
    return os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)


def _read_until(fd: int, n: int, timeout_s: float) -> bytes:
    got = bytearray()
    deadline = time.monotonic() + timeout_s
    while len(got) < n and time.monotonic() < deadline:
        if select.select([fd], [], [], 0.05)[0]:
            got += os.read(fd, 65536)
    return bytes(got)


# ----------------------------------------------------------------------------- the relay


def test_that_the_relay_paces_bytes_to_a_tenth_of_the_baud_rate_in_both_directions():
    payload = bytes(range(256)) * 12  # 3072 bytes: 0.533 s at 57600 baud (5760 B/s)
    with PtyRelay(57600, buffer_bytes=8192) as relay:
        a, b = relay.paths
        fa, fb = _open_raw(a), _open_raw(b)
        try:
            for src, dst in ((fa, fb), (fb, fa)):
                t0 = time.monotonic()
                os.write(src, payload)
                got = _read_until(dst, len(payload), 5.0)
                took = time.monotonic() - t0
                assert got == payload                      # raw: no echo, no CR/LF mangling
                # a pty alone takes microseconds; the wire takes len / 5760 s (the first burst
                # of 4 ms of wire time goes at once)
                assert len(payload) / 5760 - 0.01 <= took <= len(payload) / 5760 + 0.25
        finally:
            os.close(fa)
            os.close(fb)
        c = relay.counters()
    assert c["a_to_b"]["delivered"] == c["b_to_a"]["delivered"] == len(payload)
    assert c["a_to_b"]["dropped"] == c["b_to_a"]["dropped"] == 0


def test_that_an_overrun_drops_the_oldest_bytes_and_counts_them():
    with PtyRelay(9600, buffer_bytes=256) as relay:   # 960 B/s
        a, b = relay.paths
        fa, fb = _open_raw(a), _open_raw(b)
        try:
            os.write(fa, b"\x00" * 2000 + bytes(range(200)))   # far more than 256 bytes at once
            got = _read_until(fb, 400, 1.5)
        finally:
            os.close(fa)
            os.close(fb)
        c = relay.counters()["a_to_b"]
    assert c["received"] == 2200
    assert c["dropped"] >= 2200 - 256 - 10 and c["peak_queued"] == 256
    assert got.endswith(bytes(range(200)))     # the newest bytes survive the overrun
    assert c["received"] == c["delivered"] + c["dropped"]


def test_that_the_relay_cli_prints_both_paths_and_its_counters_on_sigterm(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "sitl_mock.pty_relay", "--baud", "115200"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        first = proc.stdout.readline().split()
        assert len(first) == 2 and all(p.startswith("/dev/") for p in first)
        fa, fb = _open_raw(first[0]), _open_raw(first[1])
        os.write(fa, b"hello")
        assert _read_until(fb, 5, 3.0) == b"hello"
        os.close(fa)
        os.close(fb)
        proc.terminate()
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
    assert proc.returncode == 0
    counters = json.loads(out.strip().splitlines()[-1])
    assert counters["baud"] == 115200 and counters["a_to_b"]["delivered"] == 5


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"baud": 100}, "allowed an integer 300"),
    ({"baud": 57600, "buffer_bytes": 8}, "buffer_bytes = 8"),
])
def test_that_bad_relay_settings_are_refused_naming_what_is_allowed(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PtyRelay(**kwargs)


# ----------------------------------------------------------------------------- fly over the relay


class SerialFlight:
    """The mock vehicle on slave A of a paced relay, `asmc-offboard fly` on slave B."""

    def __init__(self, tmp_path: Path, relay_baud: int, autopilot: str = "ardupilot") -> None:
        self.tmp = tmp_path
        self.relay = PtyRelay(relay_baud)
        self.autopilot = autopilot
        self.mock: subprocess.Popen | None = None
        self.mock_csv = tmp_path / "mock.csv"

    def __enter__(self) -> Self:
        a, self.device = self.relay.start().paths
        self.mock = subprocess.Popen(
            # the link budget over a UART, not tracking: the ideal vehicle (docs/mock.md)
            [sys.executable, "-m", "sitl_mock", "--autopilot", self.autopilot, "--ideal",
             "--connect",
             f"{a},{self.relay.baud}", "--speedup", "1", "--log", str(self.mock_csv)],
            cwd=ROOT, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True)
        return self

    def fly(self, url_baud: int, level: str = "attitude") -> tuple[int, str, dict, dict]:
        """Fly the short mission; (exit code, CLI output, flight-log columns, meta.json)."""
        mission = self.tmp / "serial_hop.yaml"
        mission.write_text(json.dumps(MISSION))
        log = self.tmp / "log"
        argv = [sys.executable, "-m", "asmc_offboard.cli", "fly", str(mission), "--connect",
                f"{self.device},{url_baud}", "--autopilot", self.autopilot, "--level", level,
                "--log", str(log), "--quiet", "--connect-timeout", "60"]
        if self.autopilot == "ardupilot":
            argv.append("--set-guid-options")
        proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=180,
                              stdin=subprocess.DEVNULL, check=False)
        data, meta = read_flight_log(log) if (log / "flight.csv").exists() else ({}, {})
        if not meta and (log / "meta.json").exists():
            meta = json.loads((log / "meta.json").read_text())
        self.log = log
        return proc.returncode, proc.stdout + proc.stderr, data, meta

    def __exit__(self, *exc: object) -> None:
        if self.mock is not None and self.mock.poll() is None:
            stop_process(self.mock, 10.0)
        self.relay.stop()


def vehicle_armed_ever(tlog: Path) -> tuple[bool, bool]:
    """(an ARM command was sent, the vehicle reported itself armed) from the flight's .tlog."""
    log = mavutil.mavlogfile(str(tlog), robust_parsing=True)
    arm_sent = armed = False
    while (m := log.recv_match(type=["COMMAND_LONG", "HEARTBEAT"])) is not None:
        if m.get_type() == "COMMAND_LONG" and m.command == 400 and m.param1 == 1:
            arm_sent = True
        if (m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1
                and m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED):
            armed = True
    return arm_sent, armed


def dt_median_s(data: dict) -> float:
    return float(np.median(data["dt_s"][1:]))


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_that_a_mission_finishes_over_a_921600_baud_relay_at_the_full_rate(tmp_path, autopilot):
    with SerialFlight(tmp_path, 921600, autopilot) as f:
        rc, out, data, meta = f.fly(921600)
        counters = f.relay.counters()
    assert rc == 0, out[-3000:]
    assert meta["exit_reason"] == "finished" and meta["handback_ok"], meta
    assert meta["link_plan"]["baud"] == 921600 and meta["telemetry_rate_hz"] == 50.0
    assert 48.0 <= meta["telemetry_measured_hz"] <= 51.0
    assert dt_median_s(data) == pytest.approx(0.02, abs=0.002)
    assert counters["a_to_b"]["dropped"] == counters["b_to_a"]["dropped"] == 0
    assert "serial link 921600 baud" in out


def test_that_57600_baud_flies_the_attitude_level_at_the_32_hz_it_carries(tmp_path):
    with SerialFlight(tmp_path, 57600) as f:
        rc, out, data, meta = f.fly(57600)
        counters = f.relay.counters()
    assert rc == 0, out[-3000:]
    # (0.6 x 5760 B/s - 159 B/s of other streams) / 100 B per sample = 32.97 -> 32 Hz >= 24 Hz
    assert meta["link_plan"]["rate_hz"] == 32.0 and meta["min_control_rate_hz"] == 24.0
    assert "32 Hz (lowered to fit)" in out
    assert 30.0 <= meta["telemetry_measured_hz"] <= 33.0
    assert dt_median_s(data) == pytest.approx(1 / 32, rel=0.1)
    # it completes and never loses control: no breach, LAND confirmed, small errors throughout
    assert meta["exit_reason"] == "finished" and meta["handback_mode"] == "land"
    assert meta["handback_ok"]
    err = np.linalg.norm(np.stack([data[f"err_{a}_m"] for a in "xyz"], axis=1), axis=1)
    assert err.max() < 0.3
    assert counters["a_to_b"]["dropped"] == counters["b_to_a"]["dropped"] == 0


def test_that_57600_baud_refuses_the_rates_level_before_arming(tmp_path):
    with SerialFlight(tmp_path, 57600) as f:
        rc, out, _data, meta = f.fly(57600, level="rates")
        tlog = f.log / TLOG_NAME
    assert rc == 2, out[-3000:]
    assert "57600-baud serial link carries at most 32" in out
    assert ">= 60 Hz (command filter (rates level)" in out and "not arming" in out
    assert meta["exit_reason"] == "error" and "LinkTooSlow" in meta["exit_detail"]
    assert vehicle_armed_ever(tlog) == (False, False)


def test_that_a_link_slower_than_its_url_says_is_refused_before_arming(tmp_path):
    # the relay carries 38400 baud but the URL says 921600 (a radio whose air rate is lower):
    # 50 Hz of telemetry does not fit, the samples queue and fall behind the vehicle clock
    with SerialFlight(tmp_path, 38400) as f:
        rc, out, _data, meta = f.fly(921600)
        tlog = f.log / TLOG_NAME
    assert rc == 2, out[-3000:]
    assert "921600-baud serial link does not keep up" in out and "not arming" in out
    assert meta["exit_reason"] == "error" and "LinkTooSlow" in meta["exit_detail"]
    assert vehicle_armed_ever(tlog) == (False, False)
