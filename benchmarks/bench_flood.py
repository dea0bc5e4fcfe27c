"""A mock hover under a junk flood: does the flight finish, and how old does telemetry get?

The mock vehicle (``python -m sitl_mock``, PX4 personality, ideal vehicle) runs in its own
process and streams to our ``udpin`` port; once the link has pinned it, a second process
(``scripts/junk_flood.py``) sends 64 KB junk datagrams to the same port from another port, at
``--rate-hz`` (0: as fast as one process can send), for the whole flight. Measured here, in the
companion process: every 5 ms the age of the newest telemetry sample (`Link.telemetry_age_s`,
from the first sample until the flight ends), the receive thread's CPU time
(``pthread_getcpuclockid``), the link's counters and the size of ``flight.tlog``.

    .venv/bin/python benchmarks/bench_flood.py --rate-hz 20
    .venv/bin/python benchmarks/bench_flood.py --rate-hz 0 --json
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_OFFBOARD,
    DEFAULT_VEHICLE,
    mission_path,
)
from asmc_offboard.flight.log import TLOG_NAME
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.settings import load_offboard
from asmc_offboard.flight.types import CommandLevel
from asmc_offboard.link import Link
from asmc_offboard.link.loopback import free_port, stop_process
from asmc_offboard.mission import load_mission

ROOT = Path(__file__).resolve().parents[1]
FLOODER = ROOT / "scripts" / "junk_flood.py"


def _thread_cpu_s(name_prefix: str) -> float:
    for th in threading.enumerate():
        if th.name.startswith(name_prefix) and th.ident is not None:
            return time.clock_gettime(time.pthread_getcpuclockid(th.ident))
    return float("nan")


async def fly_under_flood(rate_hz: float, log_dir: Path, size: int = 65000,
                          flood_s: float = 40.0) -> dict:
    port = free_port()
    mock = subprocess.Popen([sys.executable, "-m", "sitl_mock", "--autopilot", "px4", "--ideal",
                             "--speedup", "1", "--ready-after", "1",
                             "--connect", f"udpout:127.0.0.1:{port}"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    flooder = None
    try:
        link = await Link.connect(f"udpin:127.0.0.1:{port}", timeout_s=60.0,
                                  tlog_path=str(log_dir / TLOG_NAME))
        flooder = subprocess.Popen([sys.executable, str(FLOODER), "--port", str(port),
                                    "--rate-hz", f"{rate_hz:g}", "--seconds", f"{flood_s:g}",
                                    "--size", str(size)], stdout=subprocess.PIPE)
        ages: list[float] = []
        done = asyncio.Event()

        async def sample() -> None:
            while not done.is_set():
                age = link.telemetry_age_s()
                if np.isfinite(age):
                    ages.append(age)
                await asyncio.sleep(0.005)

        cpu0, t0 = _thread_cpu_s("mavlink-rx"), time.monotonic()
        sampler = asyncio.create_task(sample())
        try:
            result, _ = await fly_mission(
                link, load_mission(mission_path("hover")), CommandLevel.ATTITUDE,
                load_offboard(DEFAULT_OFFBOARD, status_period_s=0.0), log_dir,
                handle_signals=False, controller=load_controller(DEFAULT_CONTROLLER),
                vehicle=load_vehicle(DEFAULT_VEHICLE))
        finally:
            done.set()
            await sampler
            cpu1, t1 = _thread_cpu_s("mavlink-rx"), time.monotonic()
            stats = link.stats()
            await link.close()
    finally:
        sent: dict = {}
        if flooder is not None:
            flooder.send_signal(signal.SIGINT)  # it stops and reports what it sent
            out, _ = flooder.communicate(timeout=10)
            lines = [ln for ln in out.decode().splitlines() if ln.startswith("{")]
            sent = json.loads(lines[-1]) if lines else {"sent": None}
        stop_process(mock, 10.0)
    a = np.asarray(ages)
    return {
        "rate_hz_asked": rate_hz, "datagram_bytes": size,
        "flood": sent, "result": result.reason.value, "handback_ok": result.handback_ok,
        "detail": result.detail,
        "telemetry_age_s": {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
                            "max": float(a.max()), "samples": int(a.size)},
        "rx_thread_cpu_s": cpu1 - cpu0, "flight_wall_s": t1 - t0,
        "rx_thread_cpu_share": (cpu1 - cpu0) / (t1 - t0),
        "tlog_bytes": (log_dir / TLOG_NAME).stat().st_size,
        "link": dataclasses.asdict(stats),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate-hz", type=float, default=20.0, help="junk datagrams/s; 0 = flat out")
    p.add_argument("--size", type=int, default=65000, help="bytes per junk datagram")
    p.add_argument("--log", type=Path, default=None, help="flight log folder (default: a temp)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = asyncio.run(fly_under_flood(a.rate_hz, a.log or Path(tmp) / "log", a.size))
    if a.json:
        print(json.dumps(out))
    else:
        age = out["telemetry_age_s"]
        print(f"flood {out['flood'].get('sent')} x {a.size} B at "
              f"{out['flood'].get('rate_hz', 0):.0f}/s: {out['result']} (hand-back ok "
              f"{out['handback_ok']}); telemetry age p50 {age['p50'] * 1e3:.1f} ms, p99 "
              f"{age['p99'] * 1e3:.1f} ms, max {age['max'] * 1e3:.1f} ms; rx thread CPU "
              f"{out['rx_thread_cpu_share'] * 100:.0f}%; tlog {out['tlog_bytes'] / 1e3:.0f} kB; "
              f"rx_spoofed {out['link']['rx_spoofed']}, rx_bad {out['link']['rx_bad']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
