"""`report` on the autopilot's own log (sim/autopilot_log.py): PX4 ULog and ArduPilot dataflash,
estimate and simulator truth aligned to flight.csv by boot time, RMSE side by side."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from autopilot_logs import write_dataflash, write_ulog

from asmc_offboard.flight.log import read_flight_log, steady_state_mask
from asmc_offboard.sim.autopilot_log import read_autopilot_log, tracking_rmse

sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent.parent / "flight"))
from test_log import synthetic_rows, write_log  # noqa: E402

# flight.csv: t_boot 100..110 s, ref = (sin .5t, 1 - cos .5t, 1), our telemetry 3 cm off in x.
# The autopilot's logs start at 95 s on the ground; in flight its estimate is 5 cm off in y and
# the truth 10 cm off in z, and the truth's origin is 0.2 m east of the estimator's.
EST_ERR, TRUTH_ERR, ORIGIN = np.array([0, .05, 0]), np.array([0, 0, .10]), np.array([.2, 0, 0])


def _series(t_boot_s):
    t = t_boot_s - 100.0
    ref = np.stack([np.sin(.5 * t), 1 - np.cos(.5 * t), np.ones_like(t)], axis=1)
    ground = (t < 0)[:, None]
    est = np.where(ground, 0.0, ref + EST_ERR)
    truth = np.where(ground, 0.0, ref + TRUTH_ERR) - ORIGIN
    return est, truth


def _ned(enu):
    return enu[:, 1], enu[:, 0], -enu[:, 2]


@pytest.fixture
def flight_dir(tmp_path):
    return write_log(tmp_path / "log", synthetic_rows())


def _ulog(path, with_truth=True):
    t = np.arange(95.0, 111.0, 0.01)
    est, truth = _series(t)
    topics = {"vehicle_local_position": dict(zip("txyz", (t * 1e6, *_ned(est))))}
    if with_truth:
        topics["vehicle_local_position_groundtruth"] = dict(zip("txyz", (t * 1e6, *_ned(truth))))
    topics = {k: {("timestamp" if f == "t" else f): v for f, v in d.items()}
              for k, d in topics.items()}
    return write_ulog(path, topics)


def _bin(path):
    t = np.arange(95.0, 111.0, 0.01)
    est, truth = _series(t)
    n, e, d = _ned(est)
    tn, te, td = _ned(truth)
    return write_dataflash(path, {
        "XKF1": ("QBfff", "TimeUS,C,PN,PE,PD",
                 [(int(u * 1e6), c, a, b, z) for u, a, b, z in zip(t, n, e, d) for c in (0, 1)]),
        "SIM2": ("Qddd", "TimeUS,PN,PE,PD",
                 [(int(u * 1e6), a, b, z) for u, a, b, z in zip(t, tn, te, td)])})


@pytest.mark.parametrize("make, kind", [(_ulog, "ulog"), (_bin, "dataflash")])
def test_that_estimate_and_truth_rmse_match_the_known_offsets(flight_dir, tmp_path, make, kind):
    ap = read_autopilot_log(make(tmp_path / ("f.ulg" if kind == "ulog" else "f.BIN")))
    assert ap.kind == kind
    data, _ = read_flight_log(flight_dir)
    r = tracking_rmse(data, steady_state_mask(data), ap)
    assert r["rows"] > 50
    np.testing.assert_allclose([r["telemetry_m"], r["estimate_m"], r["truth_m"]],
                               [0.03, 0.05, 0.10], atol=2e-4)
    assert r["truth_origin_offset_m"] == pytest.approx(0.2, abs=1e-4)
    assert r["estimate_vs_truth_m"] == pytest.approx(np.hypot(.05, .10), abs=2e-4)


def test_that_a_ulog_without_truth_reports_the_estimate_only(flight_dir, tmp_path):
    ap = read_autopilot_log(_ulog(tmp_path / "f.ulg", with_truth=False))
    data, _ = read_flight_log(flight_dir)
    r = tracking_rmse(data, steady_state_mask(data), ap)
    assert r["estimate_m"] == pytest.approx(0.05, abs=2e-4)
    assert r["truth_source"] is None and np.isnan(r["truth_m"])


def test_that_report_prints_the_rmse_side_by_side(flight_dir, tmp_path):
    _bin(flight_dir / "00000001.BIN")  # found in the log folder without --autopilot-log
    proc = subprocess.run([sys.executable, "-m", "asmc_offboard", "report", str(flight_dir),
                           "--no-plots"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    (est,) = [ln for ln in lines if ln.startswith("  the estimator")]
    (truth,) = [ln for ln in lines if ln.startswith("  the simulator's truth")]
    assert est.split()[2:4] == ["0.0500", "m"] and "XKF1" in est
    assert truth.split()[3:5] == ["0.1000", "m"] and "SIM2" in truth
    block = lines[lines.index(est) - 3: lines.index(truth) + 2]
    assert block[0].startswith("tracking RMSE") and block[-1].startswith("  (truth origin moved")
    assert all(len(ln) <= 80 for ln in block)
    doc = json.loads((flight_dir / "report" / "metrics.json").read_text())
    assert doc["autopilot_log"]["kind"] == "dataflash"


def test_that_a_foreign_autopilot_log_is_one_line(flight_dir, tmp_path):
    bad = tmp_path / "x.ulg"
    bad.write_bytes(b"not a ulog at all")
    proc = subprocess.run([sys.executable, "-m", "asmc_offboard", "report", str(flight_dir),
                           "--no-plots", "--autopilot-log", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{bad}: not a readable PX4 ULog" in proc.stderr
