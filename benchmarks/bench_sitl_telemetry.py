"""Which telemetry rates real PX4 / ArduPilot SITL deliver for the messages the controller uses.

Starts the autopilot (tests/sitl_autopilots.py), connects with pymavlink, waits for a local
position, then for each requested rate asks for LOCAL_POSITION_NED and ATTITUDE_QUATERNION with
SET_MESSAGE_INTERVAL and measures, over `--seconds` of wall time, each message's delivered rate and
the spacing of the vehicle's own time stamps (time_boot_ms: p50 / p5 / p95 / max):

    .venv/bin/python benchmarks/bench_sitl_telemetry.py --autopilot px4 --rates 50 100 200
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from pymavlink import mavutil

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from sitl_autopilots import AUTOPILOTS

MSGS = {"LOCAL_POSITION_NED": 32, "ATTITUDE_QUATERNION": 31}


def measure(m, rate_hz: float, seconds: float) -> dict[str, dict[str, float]]:
    for mid in MSGS.values():
        m.mav.command_long_send(m.target_system, m.target_component, 511, 0, mid, 1e6 / rate_hz,
                                0, 0, 0, 0, 0)
    end = time.monotonic() + 1.0          # let the new interval take effect
    while time.monotonic() < end:
        m.recv_match(blocking=True, timeout=0.1)
    stamps: dict[str, list[float]] = {n: [] for n in MSGS}
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        msg = m.recv_match(type=list(MSGS), blocking=True, timeout=0.1)
        if msg is not None and msg.get_srcSystem() == m.target_system:
            stamps[msg.get_type()].append(msg.time_boot_ms / 1000.0)
    out = {}
    for name, ts in stamps.items():
        d = np.diff(np.array(ts)) * 1e3
        out[name] = {"hz": len(ts) / seconds,
                     "p50_ms": float(np.median(d)) if len(d) else float("nan"),
                     "p5_ms": float(np.percentile(d, 5)) if len(d) else float("nan"),
                     "p95_ms": float(np.percentile(d, 95)) if len(d) else float("nan"),
                     "max_ms": float(d.max()) if len(d) else float("nan")}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--autopilot", default="px4", choices=AUTOPILOTS)
    p.add_argument("--rates", type=float, nargs="+", default=[50.0, 100.0, 200.0])
    p.add_argument("--seconds", type=float, default=5.0)
    args = p.parse_args(argv)
    cls = AUTOPILOTS[args.autopilot]
    if cls.missing():
        print(cls.missing(), file=sys.stderr)
        return 1
    with cls():
        deadline = time.monotonic() + 30
        while True:
            try:
                m = mavutil.mavlink_connection(cls.url, source_system=245, source_component=190)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        m.wait_heartbeat(timeout=30)
        ready = time.monotonic() + 90
        while time.monotonic() < ready:     # ArduPilot: LOCAL_POSITION_NED only after the EKF origin
            measure_ready = measure(m, 10.0, 1.0)
            if measure_ready["LOCAL_POSITION_NED"]["hz"] > 0:
                break
        print(f"{cls.version}: requested Hz | message | delivered Hz | time_boot spacing "
              "p50 / p5 / p95 / max [ms]")
        for rate in args.rates:
            for name, r in measure(m, rate, args.seconds).items():
                print(f"| {rate:g} | {name} | {r['hz']:.1f} | {r['p50_ms']:.0f} / {r['p5_ms']:.0f}"
                      f" / {r['p95_ms']:.0f} / {r['max_ms']:.0f} |", flush=True)
        m.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
