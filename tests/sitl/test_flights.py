"""End-to-end flights against REAL PX4 and ArduPilot SITL, at real time (marked `sitl`).

Each test starts its own autopilot (tests/sitl_autopilots.py), flies a bundled mission with the
real CLI in its own process (`asmc-offboard fly ... --connect URL`), and always stops the autopilot
and removes what it wrote. Without the binaries (CI) every test skips and says which path is absent.

Run them, one autopilot at a time, on an otherwise idle machine (docs/sitl.md):

    .venv/bin/python -m pytest -m sitl -v

Bounds: the project's targets, which these flights meet (docs/results/real-autopilots.md, 2026-12-15,
3 runs each): rising circle at the attitude level PX4 <= 0.10 m (measured 0.089-0.097 m with
pymavlink and MAVSDK), ArduPilot <= 0.02 m (0.0043-0.0045 m); the rates level within 1.5x of
those (PX4 0.088-0.093 m, ArduPilot 0.0044 m); the 300 s PX4 hover max |e| <= 0.3 m (0.234-0.248 m).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bundled_configs import bundled_controller
from flight_metrics import steady_rmse
from sitl_autopilots import ArduPilotSitl, Autopilot, Px4Sitl, fly_argv

from asmc_offboard.flight.log import (
    SEGMENT_KIND_CODES,
    read_flight_log,
)
from asmc_offboard.mission import SegmentKind

pytestmark = [pytest.mark.sitl, pytest.mark.e2e, pytest.mark.timeout(1000)]

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ROOT / "configs" / "missions"


def _need(cls: type[Autopilot]) -> None:
    why = cls.missing()
    if why:
        pytest.skip(why)


def fly(ap_cls: type[Autopilot], mission: str, log_dir: Path, level: str = "attitude",
        backend: str = "pymavlink", controller: str = "asmc", extra: list[str] | None = None,
        timeout_s: float = 600.0) -> tuple[int, dict, dict, str]:
    """Start the autopilot, fly `mission` with the CLI, stop the autopilot.

    Returns (exit code, flight-log columns, meta.json, the CLI's stdout + stderr)."""
    _need(ap_cls)
    argv = fly_argv(ap_cls, MISSIONS / f"{mission}.yaml", log_dir, level, backend, controller,
                    extra)
    with ap_cls(log_path=log_dir.parent / f"{ap_cls.name}-{log_dir.name}.log"):
        proc = subprocess.run(argv, check=False, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s,
                              stdin=subprocess.DEVNULL)
    out = proc.stdout + proc.stderr
    data, meta = read_flight_log(log_dir)
    return proc.returncode, data, meta, out


def summary(name: str, rc: int, data: dict, meta: dict) -> str:
    c_end = [float(data[f"c_hat_{a}"][-1]) for a in "xyz"]
    return (f"\n{name}: exit {rc} ({meta.get('exit_reason')}), handback {meta.get('handback_mode')}"
            f" {'confirmed' if meta.get('handback_ok') else 'NOT confirmed'}, steady-state RMSE "
            f"{steady_rmse(data):.4f} m, C_hat end x/y/z {c_end[0]:.2f}/{c_end[1]:.2f}/"
            f"{c_end[2]:.2f}, rows {len(data['t_boot_s'])}")


# attitude level, steady-state RMSE, the targets: PX4 measured 0.089-0.097 m over 6 flights,
# ArduPilot 0.0043-0.0045 m (its SITL estimate is almost noise-free); the rates level within 1.5x
ATTITUDE_BOUND_M = {"px4": 0.10, "ardupilot": 0.02}

CASES = [
    pytest.param(Px4Sitl, "attitude", "pymavlink", id="px4-attitude-pymavlink"),
    pytest.param(Px4Sitl, "attitude", "mavsdk", id="px4-attitude-mavsdk"),
    pytest.param(Px4Sitl, "rates", "pymavlink", id="px4-rates-pymavlink"),
    pytest.param(ArduPilotSitl, "attitude", "pymavlink", id="ardupilot-attitude-pymavlink"),
    pytest.param(ArduPilotSitl, "attitude", "mavsdk", id="ardupilot-attitude-mavsdk"),
    pytest.param(ArduPilotSitl, "rates", "pymavlink", id="ardupilot-rates-pymavlink"),
]


@pytest.mark.parametrize(("ap_cls", "level", "backend"), CASES)
def test_that_the_rising_circle_finishes_on_a_real_autopilot(tmp_path, ap_cls, level, backend):
    rc, data, meta, out = fly(ap_cls, "rising_circle", tmp_path / "log", level, backend)
    print(summary(f"{ap_cls.name} {level} {backend}", rc, data, meta))
    assert rc == 0, out[-3000:]
    assert meta["handback_mode"] == "land" and meta["handback_ok"], meta
    bound = ATTITUDE_BOUND_M[ap_cls.name] * (1.5 if level == "rates" else 1.0)
    assert steady_rmse(data) <= bound


@pytest.mark.parametrize(("ap_cls", "level"), [
    pytest.param(Px4Sitl, "attitude", id="px4-attitude"),
    pytest.param(Px4Sitl, "rates", id="px4-rates"),
    pytest.param(ArduPilotSitl, "attitude", id="ardupilot-attitude"),
    pytest.param(ArduPilotSitl, "rates", id="ardupilot-rates"),
])
def test_that_the_tour_finishes_on_a_real_autopilot(tmp_path, ap_cls, level):
    rc, data, meta, out = fly(ap_cls, "tour", tmp_path / "log", level)
    print(summary(f"{ap_cls.name} tour {level}", rc, data, meta))
    assert rc == 0, out[-3000:]
    assert meta["handback_mode"] == "land" and meta["handback_ok"], meta


def test_that_a_five_minute_hover_on_px4_keeps_the_switching_gain_low(tmp_path):
    """Estimate noise and attitude-loop lag alone must not ratchet Ĉ (the paper's law did)."""
    mission = tmp_path / "hover300.yaml"
    mission.write_text(json.dumps({
        "name": "hover-300s",
        "safety": {"geofence_enu_m": {"x": [-3, 3], "y": [-3, 3], "z": [-0.5, 4]},
                   "max_tilt_deg": 30, "max_speed_m_s": 2.0, "min_altitude_m": 0.3},
        "segments": [{"kind": "takeoff", "altitude_m": 2.0, "speed_m_s": 0.5},
                     {"kind": "hold", "duration_s": 300.0},
                     {"kind": "land", "speed_m_s": 0.4}]}))
    _need(Px4Sitl)
    log = tmp_path / "log"
    argv = [sys.executable, "-m", "asmc_offboard.cli", "fly", str(mission), "--connect",
            Px4Sitl.url, "--autopilot", "px4", "--log", str(log), "--quiet"]
    with Px4Sitl(log_path=tmp_path / "px4.log"):
        proc = subprocess.run(argv, check=False, cwd=ROOT, capture_output=True, text=True, timeout=900,
                              stdin=subprocess.DEVNULL)
    data, _ = read_flight_log(log)
    hold = data["segment_kind"] == SEGMENT_KIND_CODES[SegmentKind.HOLD]
    err = np.linalg.norm(np.stack([data[f"err_{a}_m"] for a in "xyz"], axis=1), axis=1)
    c_end = {a: float(data[f"c_hat_{a}"][-1]) for a in "xyz"}
    print(f"\npx4 hover 300 s: exit {proc.returncode}, max |e| in hold {err[hold].max():.3f} m, "
          f"C_hat end {c_end}")
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    caps = {a: bundled_controller().asmc.channel(a).c_hat_max for a in "xyz"}
    for a in "xyz":
        assert c_end[a] < 0.5 * caps[a], (a, c_end[a], caps[a])
    # the target; measured 0.234 / 0.246 / 0.248 m (RMS 0.083-0.085 m) on 2026-12-15
    # (benchmarks/missions/hover_300s.yaml, scripts/hover_report.py); 0.41 m with the proposed gains
    assert err[hold].max() <= 0.3


@pytest.mark.parametrize("ap_cls", [pytest.param(Px4Sitl, id="px4"),
                                    pytest.param(ArduPilotSitl, id="ardupilot")])
def test_that_the_gate_rejects_no_genuine_sample_in_brisk_manoeuvres(tmp_path, ap_cls):
    """Issue 23: real PX4 rolled 52° in 120 ms and the gate rejected 12 genuine samples. On
    2026-12-20 the brisk mission (27.6° peak tilt, 2.5 m/s legs) flew with 0 rejected on both
    autopilots but the samples before a reported estimator reset arrived (PX4's in-flight yaw
    alignment: 1 sample, the reset counted from ODOMETRY); the report now explains those."""
    _need(ap_cls)
    log_dir = tmp_path / "log"
    argv = fly_argv(ap_cls, ROOT / "benchmarks" / "missions" / "brisk.yaml", log_dir)
    with ap_cls(log_path=tmp_path / f"{ap_cls.name}.log"):
        proc = subprocess.run(argv, check=False, cwd=ROOT, capture_output=True, text=True,
                              timeout=600, stdin=subprocess.DEVNULL)
    meta = json.loads((log_dir / "meta.json").read_text())
    link = meta["link"]
    print(f"\n{ap_cls.name} brisk: exit {proc.returncode}, rejected armed "
          f"{link['rx_implausible_armed']}, resets {link['estimator_resets']}, explained by "
          f"them {link['rx_reset_explained']}")
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    # the samples that arrived before a reset's 10 Hz report are explained by it: none is left
    # counted as implausible
    assert link["rx_implausible_armed"] == 0
    assert link["rx_reset_explained"] <= 5 * link["estimator_resets"]
