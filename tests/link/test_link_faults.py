"""Faults that must never block the hand-back: a full disk under the tlog, a timestamp file
that cannot be written, errors while closing. Real files (/dev/full), real UDP sockets on
127.0.0.1 and, for the flight, the mock vehicle in its own process.

Before (issue 23): with the log on a full disk every send raised after the packet had gone
out and incoming messages were dropped before any handler; a failed signing-timestamp save
silently stopped the companion heartbeat; `close()` re-raised before closing anything.
"""

from __future__ import annotations

import asyncio
import os
import socket
import stat
import time
from pathlib import Path

import pytest
from bundled_configs import bundled_controller, bundled_offboard, bundled_vehicle
from conftest_mock import free_port, mock_process
from pymavlink.dialects.v20 import ardupilotmega as ml

from asmc_offboard.cli.fly_cmd import connect_with_retry
from asmc_offboard.config.bundled import mission_path
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link import pymavlink_backend
from asmc_offboard.link.pymavlink_backend import PymavlinkLink
from asmc_offboard.link.pymavlink_transport import open_transport
from asmc_offboard.link.signing import SigningConfig
from asmc_offboard.link.tlog import TlogWriter
from asmc_offboard.mission import load_mission

FULL = Path("/dev/full")
needs_dev_full = pytest.mark.skipif(not FULL.exists(), reason="needs /dev/full (Linux)")


@needs_dev_full
def test_that_a_tlog_on_a_full_disk_records_the_error_and_never_raises():
    w = TlogWriter(FULL, flush_every=10).open()
    for _ in range(100):
        w.write(b"\xfd" + bytes(20))
    w.close()
    assert w.errors >= 1 and "No space left" in w.last_error
    assert w.packets_written + w.packets_dropped == 100 and w.packets_dropped >= 90


def test_that_the_tlog_is_created_0600_whatever_the_umask_or_an_older_file(tmp_path):
    old = os.umask(0)
    try:
        path = tmp_path / "flight.tlog"
        path.write_bytes(b"old")
        path.chmod(0o644)
        TlogWriter(path).open().close()
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
        fresh = tmp_path / "sub" / "f.tlog"
        TlogWriter(fresh).open().close()
        assert stat.S_IMODE(fresh.stat().st_mode) == 0o600
    finally:
        os.umask(old)


async def _heartbeats_while_the_timestamp_cannot_be_saved(tmp_path: Path) -> tuple[int, object]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.2)
    keys = tmp_path / "keys"
    keys.mkdir()
    cfg = SigningConfig(bytes(range(32)), timestamp_file=keys / "key.timestamp")
    url = f"udpout:127.0.0.1:{rx.getsockname()[1]}"
    conn = open_transport(url, 1.0)
    link = PymavlinkLink(url, conn, asyncio.get_running_loop(), None, True, 1, cfg)
    (keys / "key.timestamp").unlink()
    keys.rmdir()
    keys.write_text("x")  # from now on keys/key.timestamp cannot be written: ENOTDIR
    link.start(None)
    beats = 0
    parser = ml.MAVLink(None)
    deadline = time.monotonic() + 2.6
    try:
        while time.monotonic() < deadline:
            try:
                data = await asyncio.to_thread(rx.recv, 4096)
            except TimeoutError:
                continue
            for m in parser.parse_buffer(data) or []:
                beats += m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191
    finally:
        await link.close()  # the last save fails too: recorded, not raised
        rx.close()
    return beats, link


def test_that_a_failing_timestamp_save_neither_stops_the_heartbeat_nor_raises(tmp_path,
                                                                             monkeypatch):
    monkeypatch.setattr(pymavlink_backend, "TIMESTAMP_SAVE_PERIOD_S", 0.0)  # save every beat
    beats, link = asyncio.run(_heartbeats_while_the_timestamp_cannot_be_saved(tmp_path))
    assert beats >= 2  # 1 Hz for 2.6 s: one at once, then every second
    assert link.stats().io_errors >= beats + 1  # a failed save per beat, and one at close
    assert all("cannot write signing timestamp" in e for e in link.io_errors)


@needs_dev_full
@pytest.mark.e2e
@pytest.mark.timeout(180)
def test_that_a_mock_flight_with_its_tlog_on_a_full_disk_finishes_and_hands_back(tmp_path):
    udp = free_port()
    args = ["--autopilot", "px4", "--ideal", "--speedup", "3", "--ready-after", "1",
            "--connect", f"udpout:127.0.0.1:{udp}"]

    async def fly():
        link = await connect_with_retry(f"udpin:127.0.0.1:{udp}", 60.0, None, str(FULL))
        try:
            result, _ = await fly_mission(
                link, load_mission(mission_path("hover")), CommandLevel.ATTITUDE,
                bundled_offboard(status_period_s=0.0), tmp_path / "log", handle_signals=False,
                controller=bundled_controller(), vehicle=bundled_vehicle())
            return result, link.stats()
        finally:
            await link.close()

    with mock_process(args) as mp:
        result, stats = asyncio.run(fly())
        mp.stop()
    assert result.reason is ExitReason.FINISHED, result.detail
    assert result.handback_ok  # the landing was confirmed by the vehicle's own messages
    assert stats.io_errors >= 1
    assert stats.telemetry_samples > 100  # every message still reached its handler
