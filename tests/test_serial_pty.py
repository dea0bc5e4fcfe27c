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

import pytest

from sitl_mock.pty_relay import PtyRelay

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(240)]

ROOT = Path(__file__).resolve().parent.parent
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
