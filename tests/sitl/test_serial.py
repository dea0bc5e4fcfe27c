"""REAL ArduPilot SITL over a paced serial link (marked `sitl`): its SERIAL1 on one pty of
`sitl_mock.pty_relay`, `asmc-offboard fly` on the other, at 921600 and 57600 baud.

ArduPilot runs with ``--serial0 tcp:0`` (its TCP console no longer waits for a client) and
``--serial1 uart:<pty A>:<baud>``; SERIAL1 speaks MAVLink 2 by default and Copter streams nothing
there until asked. The relay carries ``baud / 10`` bytes/s each way and drops the oldest bytes when
its 4 kB buffer overruns. Each test starts and stops its own autopilot; without the binary (CI)
they skip, naming the missing path. Run on an otherwise idle machine (docs/sitl.md):

    .venv/bin/python -m pytest tests/sitl/test_serial.py -m sitl -v

Bounds: tied to what these flights measured (docs/flying.md "Serial links", 2026-12-15).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from sitl_autopilots import ArduPilotSitl, fly_argv

from asmc_offboard.flight.log import position_rmse_m, read_flight_log, steady_state_mask
from sitl_mock.pty_relay import PtyRelay

pytestmark = [pytest.mark.sitl, pytest.mark.e2e, pytest.mark.timeout(900)]

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "configs" / "missions"


def fly_serial(tmp_path: Path, baud: int, level: str = "attitude",
               mission: str = "rising_circle") -> tuple[int, str, dict, dict, dict]:
    """Relay + ArduPilot on its SERIAL1 + the CLI on the relay's other end.

    Returns (exit code, CLI output, flight-log columns, meta.json, relay counters)."""
    why = ArduPilotSitl.missing()
    if why:
        pytest.skip(why)
    log = tmp_path / "log"
    with PtyRelay(baud) as relay:
        vehicle_side, companion_side = relay.paths
        with ArduPilotSitl(log_path=tmp_path / "ardupilot.log",
                           extra_args=["--serial0", "tcp:0",
                                       "--serial1", f"uart:{vehicle_side}:{baud}"]):
            argv = fly_argv(ArduPilotSitl, MISSIONS / f"{mission}.yaml", log, level)
            argv[argv.index("--connect") + 1] = f"{companion_side},{baud}"
            proc = subprocess.run(argv, check=False, cwd=ROOT, capture_output=True, text=True,
                                  timeout=600, stdin=subprocess.DEVNULL)
        counters = relay.counters()
    data, meta = read_flight_log(log)
    return proc.returncode, proc.stdout + proc.stderr, data, meta, counters


def achieved(data: dict, meta: dict) -> str:
    """Rates and RMSE for the test output (the numbers of docs/flying.md)."""
    dt = np.diff(data["t_boot_s"])
    return (f"telemetry requested {meta.get('telemetry_rate_hz')} Hz, measured before arming "
            f"{meta.get('telemetry_measured_hz', float('nan')):.1f} Hz; control cycles "
            f"{len(dt) + 1} at {1 / np.mean(dt):.1f} Hz, dt p5/p50/p95 "
            f"{np.percentile(dt, 5) * 1e3:.0f}/{np.percentile(dt, 50) * 1e3:.0f}/"
            f"{np.percentile(dt, 95) * 1e3:.0f} ms, max {dt.max() * 1e3:.0f} ms; steady-state RMSE "
            f"{position_rmse_m(data, steady_state_mask(data)):.4f} m")


def test_that_the_rising_circle_finishes_on_real_ardupilot_over_a_921600_baud_pty(tmp_path):
    rc, out, data, meta, relay = fly_serial(tmp_path, 921600)
    print("\n921600:", achieved(data, meta), relay)
    assert rc == 0, out[-3000:]
    assert meta["exit_reason"] == "finished"
    assert meta["handback_mode"] == "land" and meta["handback_ok"], meta
    assert meta["link_plan"]["rate_hz"] == 50.0
    assert meta["telemetry_measured_hz"] >= 48.0
    assert float(np.median(np.diff(data["t_boot_s"]))) == pytest.approx(0.02, abs=0.002)
    # the same bound as over TCP (test_sitl_flights.py: ArduPilot 0.016 m measured)
    assert position_rmse_m(data, steady_state_mask(data)) <= 0.02
    assert relay["a_to_b"]["dropped"] == relay["b_to_a"]["dropped"] == 0


def test_that_57600_baud_flies_the_rising_circle_at_the_rate_the_link_carries(tmp_path):
    """57600 baud carries 32 samples/s in 60 % of its bandwidth, above the attitude level's 24 Hz:
    it completes at that rate (it does not arm and then lose control)."""
    rc, out, data, meta, relay = fly_serial(tmp_path, 57600)
    print("\n57600:", achieved(data, meta), relay)
    assert "telemetry and setpoints at 32 Hz (lowered to fit)" in out
    assert rc == 0, out[-3000:]
    assert meta["exit_reason"] == "finished"
    assert meta["handback_mode"] == "land" and meta["handback_ok"], meta
    assert 30.0 <= meta["telemetry_measured_hz"] <= 33.0
    assert float(np.median(np.diff(data["t_boot_s"]))) == pytest.approx(1 / 32, rel=0.1)
    assert position_rmse_m(data, steady_state_mask(data)) <= RMSE_57600_BOUND_M
    assert relay["a_to_b"]["dropped"] == relay["b_to_a"]["dropped"] == 0


def test_that_57600_baud_refuses_the_rates_level_before_arming(tmp_path):
    """The rates level (its 30 rad/s command filter) needs 60 Hz; 57600 baud carries 32: refused
    before any request is made of the vehicle."""
    rc, out, _data, meta, _relay = fly_serial(tmp_path, 57600, level="rates")
    assert rc == 2, out[-3000:]
    assert "57600-baud serial link carries at most 32" in out and ">= 60 Hz" in out
    assert "not arming" in out
    assert meta["exit_reason"] == "error" and "LinkTooSlow" in meta["exit_detail"]
    assert meta.get("phases") is None   # no session ran: no stream request, no mode, no arming


# measured 0.0157 m at 32 Hz (921600 at 50 Hz: 0.0160 m; TCP: 0.016 m): the TCP bound holds
RMSE_57600_BOUND_M = 0.02
