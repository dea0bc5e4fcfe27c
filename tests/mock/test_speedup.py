"""`--speedup 10` flies the same trajectory as `--speedup 1` in simulated time.

The mock applies every command at an autopilot-tick boundary and its physics never looks at wall
time, so a flight of the vehicle's own modes is a function of the sim times at which the commands
landed. Those times do depend on speedup x network latency; the comparison is therefore aligned on
the sim time each command was applied (from the mock's event log) and is made per segment:
takeoff + hold (aligned on the takeoff command) and landing (aligned on the land command).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
from conftest_mock import Client, free_port, mock_process
from pymavlink.dialects.v20 import ardupilotmega as ml

pytestmark = pytest.mark.e2e

HOLD_S = 3.0


def _fly(speedup: float, log: Path) -> None:
    port = free_port()
    # bit-identical only when every command lands on the same tick: the realism model's estimate
    # error depends on the tick a command captures it (a hold target); the ideal vehicle is at
    # rest. The realistic vehicle's own determinism: test_realism.py (same seed, same ticks)
    with mock_process(["--autopilot", "px4", "--ideal", "--connect", f"udpout:127.0.0.1:{port}",
                       "--speedup", str(speedup), "--ready-after", "0.3", "--log", str(log),
                       "--log-every", "0.002"]) as mp:
        c = Client(f"udpin:127.0.0.1:{port}")
        try:
            c.hello()
            # telemetry only (the flight does not depend on it); ATTITUDE stays at 50 Hz because
            # the script times its land command by it
            c.trim_px4_streams(attitude_hz=50.0)
            c.wait_sim(0.4)
            assert c.param_set("COM_DISARM_LAND", 0.5, 9).param_value == pytest.approx(0.5)
            assert c.param_set("MPC_LAND_SPEED", 1.0, 9).param_value == pytest.approx(1.0)
            assert c.ack(ml.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ml.MAV_RESULT_ACCEPTED
            assert c.ack(ml.MAV_CMD_NAV_TAKEOFF, *[float("nan")] * 6, 488.0 + 2.0) == 0
            t_takeoff = c.sim_time_s()
            c.wait_sim(t_takeoff + HOLD_S, timeout_s=20)
            assert c.ack(ml.MAV_CMD_NAV_LAND) == ml.MAV_RESULT_ACCEPTED
            c.wait("HEARTBEAT", lambda m: not m.base_mode & ml.MAV_MODE_FLAG_SAFETY_ARMED,
                   timeout_s=20)
        finally:
            c.close()
        mp.stop()


def _load(log: Path) -> tuple[dict[int, tuple[float, ...]], dict[int, float]]:
    """Rows keyed by tick number (t / 2 ms), and the sim time of takeoff / land commands."""
    rows = {}
    with log.open() as f:
        for r in csv.DictReader(f):
            tick = round(float(r["t_s"]) / 0.002)
            rows[tick] = (float(r["x_enu_m"]), float(r["y_enu_m"]), float(r["z_enu_m"]),
                          float(r["vz_enu_m_s"]), int(r["armed"]))
    events = {}
    for line in Path(str(log) + ".events").read_text().splitlines():
        t, _, text = line.partition(",")
        for cmd in (22, 21):
            if text.startswith(f"command {cmd} ") and text.endswith("-> 0"):
                events[cmd] = round(float(t) / 0.002)
    return rows, events


def _segment_diff(a, ea, b, eb, start_cmd: int, n_ticks: int) -> tuple[float, int]:
    worst, n = 0.0, 0
    for k in range(n_ticks):
        ra, rb = a.get(ea[start_cmd] + k), b.get(eb[start_cmd] + k)
        if ra is None or rb is None:
            continue
        worst = max(worst, math.dist(ra[:3], rb[:3]))
        n += 1
    return worst, n


def test_that_speedup_10_flies_the_same_trajectory_as_speedup_1(tmp_path):
    _fly(1.0, tmp_path / "x1.csv")
    _fly(10.0, tmp_path / "x10.csv")
    a, ea = _load(tmp_path / "x1.csv")
    b, eb = _load(tmp_path / "x10.csv")
    hold_ticks = min(ea[21] - ea[22], eb[21] - eb[22])
    climb, n1 = _segment_diff(a, ea, b, eb, 22, hold_ticks)
    land, n2 = _segment_diff(a, ea, b, eb, 21, 2500)
    z_top = a[ea[21]][2]
    print(f"takeoff+hold: {n1} ticks, max |dp| = {climb:.3e} m; landing: {n2} ticks, "
          f"max |dp| = {land:.3e} m; land command at +{(ea[21] - ea[22]) * 0.002:.3f} s "
          f"(x1) vs +{(eb[21] - eb[22]) * 0.002:.3f} s (x10) after takeoff")
    assert n1 >= 0.9 * HOLD_S / 0.002 and n2 > 500
    assert z_top == pytest.approx(2.0, abs=0.3)
    assert climb < 1e-9  # bit-for-bit the same flight from the same commanded state
    # the landing starts from states that differ only by how far the still-settling hover moved
    # between the two land-command times: |dt| x speed (plus a millimetre of slack)
    dt_cmd = abs((ea[21] - ea[22]) - (eb[21] - eb[22])) * 0.002
    speed = max(abs(a[ea[21]][3]), abs(b[eb[21]][3]))
    print(f"land commands {dt_cmd * 1e3:.0f} ms apart, climb rate then {speed:.3f} m/s")
    assert land < dt_cmd * (speed + 0.05) + 1e-3
