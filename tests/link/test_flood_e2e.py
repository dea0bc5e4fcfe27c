"""A mock hover under a junk flood from another port (benchmarks/bench_flood.py, in its own
process; the mock and the flooder are processes of their own too).

64 KB junk datagrams at 20/s from another address than the pinned autopilot: dropped before
parsing, so the flight finishes, telemetry never goes stale (the stale limit is 0.5 s) and the
tlog holds the vehicle's traffic only. Before (issue 23): five such datagrams held the
autopilot's position 1.40 s and every one was written to the tlog.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.e2e, pytest.mark.timeout(240)]


def test_that_a_hover_under_a_20_per_s_64_kb_junk_flood_finishes_with_fresh_telemetry(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_flood.py"),
                           "--rate-hz", "20", "--json", "--log", str(tmp_path / "log")],
                          cwd=ROOT, capture_output=True, text=True, timeout=200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    sent = out["flood"]["sent"]
    assert out["result"] == "finished" and out["handback_ok"], out["detail"]
    assert sent > 200  # the flood covered the flight (~18 s at 20/s)
    link = out["link"]
    assert link["rx_spoofed"] >= 0.9 * sent  # dropped unparsed, counted (loopback may drop some)
    assert link["rx_bad"] == 0 and link["rx_overflow"] == 0  # none of it reached a parser
    # never stale (0.5 s; before: 1.40 s), and fresh almost always. The max over ~18 s of four
    # busy processes is one scheduling stall (24-37 ms idle), so it is held to the stale limit
    # only; the p99 is the flood's effect (20-21 ms idle)
    assert out["telemetry_age_s"]["max"] < 0.5
    assert out["telemetry_age_s"]["p99"] < 0.1
    # the vehicle's traffic only: far less than one junk datagram per second of flight
    assert out["tlog_bytes"] < 0.1 * sent * out["datagram_bytes"]
