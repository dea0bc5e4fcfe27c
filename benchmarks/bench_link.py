"""Link benchmark: setpoint stream rate and jitter, telemetry-in -> setpoint-out latency.

Both backends (pymavlink, MAVSDK) side by side in one run, over UDP loopback, against

* ``mock``: the bundled mock vehicle (``python -m sitl_mock``, PX4 personality) in its own
  process. Measured on the companion side: the interval between successive setpoint sends
  returning, and the time from a telemetry sample being received (``Telemetry.
  received_monotonic_s``: the reader thread's stamp for pymavlink; the moment MAVSDK hands the
  message to Python for MAVSDK) to the setpoint answering it having been sent.
* ``echo``: the scripted echo vehicle (``python -m sitl_mock.echo_vehicle``) in its own
  process. Measured on the vehicle side: arrival intervals of SET_ATTITUDE_TARGET and the
  round trip from the vehicle sending LOCAL_POSITION_NED to it receiving the next setpoint
  (both wire directions, each backend's whole stack).

The stream is paced with ``asyncio.sleep`` to absolute deadlines (what the control loop does);
the latency test is telemetry-driven (``await link.next_telemetry()`` then send), with
position and attitude streamed at 100 Hz.

    .venv/bin/python benchmarks/bench_link.py             # table
    .venv/bin/python benchmarks/bench_link.py --json      # one JSON document
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import subprocess
import sys
import time
from typing import Any

import numpy as np

from asmc_offboard.link import Link
from asmc_offboard.link.loopback import free_port, stop_process

RATES_HZ = (50.0, 100.0, 250.0)
TELEMETRY_HZ = 100.0
Q_LEVEL = (1.0, 0.0, 0.0, 0.0)
BACKENDS = ("pymavlink", "mavsdk")


def start_vehicle(kind: str, port: int, seconds: float) -> subprocess.Popen[str]:
    peer = f"udpout:127.0.0.1:{port}"
    if kind == "mock":
        cmd = [sys.executable, "-P", "-m", "sitl_mock", "--autopilot", "px4", "--connect", peer]
    else:
        cmd = [
            sys.executable,
            "-P",
            "-m",
            "sitl_mock.echo_vehicle",
            "--autopilot",
            "px4",
            "--connect",
            peer,
            "--duration",
            str(seconds + 30.0),
            "--heartbeat-hz",
            "5",
        ]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)


def stop_vehicle(proc: subprocess.Popen[str]) -> dict[str, Any] | None:
    """Terminate; return the echo vehicle's REPORT (None for the mock)."""
    out, _ = stop_process(proc, 10.0)
    for line in out.splitlines():
        if line.startswith("REPORT "):
            return json.loads(line[7:])
    return None


def pct(values: list[float] | np.ndarray, p: float) -> float | None:
    arr = np.asarray(values, dtype=float)
    return float(np.percentile(arr, p)) if arr.size else None


async def connect(backend: str, port: int) -> Link:
    url = f"udpin:127.0.0.1:{port}"
    if backend == "mavsdk":
        url = "mavsdk+udpin://127.0.0.1:" + str(port)
    return await Link.connect(url, timeout_s=20.0)


async def stream(link: Link, rate_hz: float, seconds: float) -> dict[str, Any]:
    """Send attitude setpoints at rate_hz to absolute deadlines; sender-side timing."""
    period = 1.0 / rate_hz
    sent: list[float] = []
    start = time.monotonic() + 0.05
    k = 0
    while True:
        deadline = start + k * period
        now = time.monotonic()
        if deadline - start > seconds:
            break
        if deadline > now:
            await asyncio.sleep(deadline - now)
        await link.send_attitude_target(Q_LEVEL, 0.3)
        sent.append(time.monotonic())
        k += 1
    t = np.asarray(sent)
    iv = np.diff(t) * 1e3
    return {
        "sent": int(t.size),
        "rate_hz": float((t.size - 1) / (t[-1] - t[0])),
        "interval_p50_ms": pct(iv, 50),
        "interval_p99_ms": pct(iv, 99),
        "interval_max_ms": pct(iv, 100),
    }


async def telemetry_driven(link: Link, seconds: float) -> dict[str, Any]:
    """Answer every telemetry sample with one setpoint; latency receive stamp -> sent."""
    await link.request_telemetry(rate_hz=TELEMETRY_HZ)
    await link.next_telemetry(timeout_s=10.0)
    lat: list[float] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        tel = await link.next_telemetry(timeout_s=1.0)
        await link.send_attitude_target(Q_LEVEL, 0.3)
        lat.append((time.monotonic() - tel.received_monotonic_s) * 1e3)
    return {"samples": len(lat), "latency_p50_ms": pct(lat, 50), "latency_p99_ms": pct(lat, 99)}


async def bench_mock(backend: str, seconds: float) -> list[dict[str, Any]]:
    port = free_port()
    proc = start_vehicle("mock", port, seconds)
    rows: list[dict[str, Any]] = []
    try:
        link = await connect(backend, port)
        try:
            for rate in RATES_HZ:
                rows.append(
                    {
                        "backend": backend,
                        "vehicle": "mock",
                        "measured_at": "sender",
                        "test": "stream",
                        "target_hz": rate,
                        **await stream(link, rate, seconds),
                    }
                )
            rows.append(
                {
                    "backend": backend,
                    "vehicle": "mock",
                    "measured_at": "sender",
                    "test": "latency",
                    "target_hz": TELEMETRY_HZ,
                    **await telemetry_driven(link, seconds),
                }
            )
        finally:
            await link.close()
    finally:
        stop_vehicle(proc)
    return rows


async def bench_echo(backend: str, seconds: float) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    for test, rate in [*(("stream", r) for r in RATES_HZ), ("latency", TELEMETRY_HZ)]:
        port = free_port()
        proc = start_vehicle("echo", port, seconds)
        try:
            link = await connect(backend, port)
            try:
                if test == "stream":
                    await stream(link, rate, seconds)
                else:
                    await telemetry_driven(link, seconds)
            finally:
                await link.close()
        finally:
            report = stop_vehicle(proc) or {}
        rows.append(
            {
                "backend": backend,
                "vehicle": "echo",
                "measured_at": "vehicle",
                "test": test,
                "target_hz": rate,
                "sent": report.get("setpoints"),
                "rate_hz": report.get("setpoint_rate_hz"),
                "interval_p50_ms": report.get("interval_p50_ms"),
                "interval_p99_ms": report.get("interval_p99_ms"),
                "interval_max_ms": report.get("interval_max_ms"),
                **(
                    {
                        "samples": report.get("latency_samples"),
                        "latency_p50_ms": report.get("latency_p50_ms"),
                        "latency_p99_ms": report.get("latency_p99_ms"),
                    }
                    if test == "latency"
                    else {}
                ),
            }
        )
    return rows


def fmt(v: Any, nd: int = 2) -> str:
    return "-" if v is None else (f"{v:.{nd}f}" if isinstance(v, float) else str(v))


def print_table(rows: list[dict[str, Any]]) -> None:
    head = (
        "backend",
        "vehicle",
        "at",
        "test",
        "target Hz",
        "achieved Hz",
        "int p50 ms",
        "int p99 ms",
        "int max ms",
        "lat p50 ms",
        "lat p99 ms",
    )
    lines = [head]
    for r in rows:
        lines.append(
            (
                r["backend"],
                r["vehicle"],
                r["measured_at"],
                r["test"],
                fmt(r["target_hz"], 0),
                fmt(r.get("rate_hz"), 1),
                fmt(r.get("interval_p50_ms")),
                fmt(r.get("interval_p99_ms")),
                fmt(r.get("interval_max_ms")),
                fmt(r.get("latency_p50_ms")),
                fmt(r.get("latency_p99_ms")),
            )
        )
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(head))]
    for n, line in enumerate(lines):
        print("  ".join(str(c).rjust(w) for c, w in zip(line, widths)))
        if n == 0:
            print("  ".join("-" * w for w in widths))


async def run(args: argparse.Namespace) -> dict[str, Any]:
    rows: list[dict[str, Any]] = []
    for vehicle in args.vehicles:
        for backend in args.backends:
            bench = bench_mock if vehicle == "mock" else bench_echo
            rows += await bench(backend, args.seconds)
    return {
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
        },
        "seconds_per_test": args.seconds,
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=3.0, help="duration of each test")
    p.add_argument("--backends", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    p.add_argument("--vehicles", nargs="+", choices=("mock", "echo"), default=["mock", "echo"])
    p.add_argument("--json", action="store_true", help="print one JSON document instead")
    args = p.parse_args(argv)
    if args.seconds <= 0:
        p.error("--seconds must be positive")
    result = asyncio.run(run(args))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print_table(result["rows"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
