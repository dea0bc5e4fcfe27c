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
from asmc_offboard.sim.autopilot_log import (
    geodetic_to_ned_m,
    ned_to_geodetic,
    read_autopilot_log,
    tracking_rmse,
    truth_in_estimate_frame,
)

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


# The logged origins, as on a real PX4 v1.16 SIH flight (06_52_23.ulg): EKF2's origin and SIH's
# (SIH_LOC_LAT0/LON0/H0, float parameters), 0.20 m south, 0.05 m east and 0.41 m up of each other;
# the altitudes are rounded to values a float holds exactly. SIH's truth starts at 0 on its origin.
EKF_ORIGIN = (47.39774504070041, 8.54559355026076, 489.0)
SIH_ORIGIN = (47.397743225097656, 8.545594215393066, 489.40625)
# ArduPilot: the EKF origin (ORGN) and SITL's home, which SIM2 counts from, at 1e-7 deg and cm.
AP_ORIGIN_E7 = (-353632610, 1491652299, 58409)
AP_HOME_E7 = (-353632640, 1491652310, 58400)
# The estimator's error while the vehicle stands on the ground before the flight (ENU, m), as
# PX4's baro left it: a ground median offset would take it for part of the origins' difference.
GROUND_ERR = np.array([.02, -.03, .30])


def _shift_ned(own, to, radius_m):
    """Where `own` origin sits in the frame of `to` (NED, m), written out independently."""
    north = np.radians(own[0] - to[0]) * radius_m
    east = np.radians(own[1] - to[1]) * radius_m * np.cos(np.radians(to[0]))
    return np.array([north, east, to[2] - own[2]])


def _geo_series(t_boot_s, shift_ned):
    """(estimate ENU, truth ENU from its own origin): in the estimator's frame the truth stands on
    the ground at its own origin, then flies ref + TRUTH_ERR; the estimate reads GROUND_ERR off the
    ground position, then ref + EST_ERR."""
    t = t_boot_s - 100.0
    ref = np.stack([np.sin(.5 * t), 1 - np.cos(.5 * t), np.ones_like(t)], axis=1)
    ground = (t < 0)[:, None]
    at_origin = np.array([shift_ned[1], shift_ned[0], -shift_ned[2]])  # ENU
    truth_e = np.where(ground, at_origin, ref + TRUTH_ERR)
    est = np.where(ground, at_origin + GROUND_ERR, ref + EST_ERR)
    return est, truth_e - at_origin


def _sih_ulog(path):
    """A ULog like SIH's: EKF2 initialising for its first 1.5 s (no origin, not valid, z running
    away as on the real log) and the truth from SIH's own origin, at 50 Hz against 125 Hz."""
    shift = _shift_ned(SIH_ORIGIN, EKF_ORIGIN, 6371000.0)
    t = np.arange(95.0, 111.0, 0.008)
    est, _ = _geo_series(t, shift)
    init = t < 96.5
    est[init] = [0.0, 0.0, 0.0]
    est[init, 2] = (t[init] - 95.0) * 1.4  # EKF2's z before baro and GPS
    n, e, d = _ned(est)
    ok = (~init).astype(float)
    ref = [np.where(init, np.nan, v) for v in EKF_ORIGIN]
    tg = np.arange(95.0, 111.0, 0.02)
    _, truth = _geo_series(tg, shift)
    tn, te, td = _ned(truth)
    ones = np.ones_like(tg)
    topics = {
        "vehicle_local_position": dict(
            timestamp=t * 1e6, x=n, y=e, z=d, xy_valid=ok, z_valid=ok, xy_global=ok, z_global=ok,
            ref_lat=ref[0], ref_lon=ref[1], ref_alt=ref[2]),
        "vehicle_local_position_groundtruth": dict(
            timestamp=tg * 1e6, x=tn, y=te, z=td, xy_valid=ones, z_valid=ones, xy_global=ones,
            z_global=ones, ref_lat=ones * SIH_ORIGIN[0], ref_lon=ones * SIH_ORIGIN[1],
            ref_alt=ones * SIH_ORIGIN[2])}
    flags = dict.fromkeys(("xy_valid", "z_valid", "xy_global", "z_global"), "uint8_t")
    return write_ulog(path, topics, types={**flags, "ref_lat": "double", "ref_lon": "double"})


def _sitl_bin(path):
    """A dataflash log like ArduPilot SITL's: XKF1 at 10 Hz from ORGN, SIM2 at 400 Hz from SITL's
    home, SIM at 10 Hz in 1e-7 deg and cm (the home is not logged)."""
    origin = np.array(AP_ORIGIN_E7, dtype=float) * (1e-7, 1e-7, 1e-2)
    home = np.array(AP_HOME_E7, dtype=float) * (1e-7, 1e-7, 1e-2)
    shift = _shift_ned(home, origin, 6378137.0)
    t = np.arange(95.0, 111.0, 0.1)
    est, _ = _geo_series(t, shift)
    ts = np.arange(95.0, 111.0, 0.0025)
    _, truth = _geo_series(ts, shift)
    n, e, d = _ned(est)
    tn, te, td = _ned(truth)
    at10 = np.round((t - 95.0) / 0.0025).astype(int)  # SIM is stamped with SIM2's TimeUS
    lat = home[0] + np.degrees(tn[at10] / 6378137.0)
    lon = home[1] + np.degrees(te[at10] / (6378137.0 * np.cos(np.radians(home[0]))))
    alt = home[2] - td[at10]
    return write_dataflash(path, {
        "ORGN": ("QBLLe", "TimeUS,Type,Lat,Lng,Alt",
                 [(int(95.05e6), k, *AP_ORIGIN_E7) for k in (0, 1)]),
        "XKF1": ("QBfff", "TimeUS,C,PN,PE,PD",
                 [(int(round(u * 1e6)), 0, a, b, z) for u, a, b, z in zip(t, n, e, d)]),
        "SIM2": ("Qddd", "TimeUS,PN,PE,PD",
                 [(int(round(u * 1e6)), a, b, z) for u, a, b, z in zip(ts, tn, te, td)]),
        "SIM": ("QfLL", "TimeUS,Alt,Lat,Lng",
                [(int(round(u * 1e6)), z, int(round(a * 1e7)), int(round(b * 1e7)))
                 for u, z, a, b in zip(t, alt, lat, lon)])})


@pytest.mark.parametrize("make, name, radius", [(_sih_ulog, "f.ulg", 6371000.0),
                                               (_sitl_bin, "f.BIN", 6378137.0)])
def test_that_the_truth_is_moved_onto_the_estimators_logged_origin(flight_dir, tmp_path, make,
                                                                   name, radius):
    # Before: PX4's truth was moved by the median (estimate - truth) over the log's first second,
    # EKF2 still initialising there (0.92 m on the real log), ArduPilot's by the same median,
    # which took the estimator's standing error for part of the origins' difference.
    ap = read_autopilot_log(make(tmp_path / name))
    data, _ = read_flight_log(flight_dir)
    r = tracking_rmse(data, steady_state_mask(data), ap)
    np.testing.assert_allclose([r["estimate_m"], r["truth_m"], r["estimate_vs_truth_m"]],
                               [0.05, 0.10, np.hypot(.05, .10)], atol=5e-4)
    if name.endswith(".ulg"):
        shift = _shift_ned(SIH_ORIGIN, EKF_ORIGIN, radius)
        assert r["truth_origin_from"].startswith("ref_lat/ref_lon/ref_alt")
    else:
        shift = _shift_ned(np.array(AP_HOME_E7) * (1e-7, 1e-7, 1e-2),
                           np.array(AP_ORIGIN_E7) * (1e-7, 1e-7, 1e-2), radius)
        assert r["truth_origin_from"].startswith("ORGN")
    assert r["truth_origin_offset_m"] == pytest.approx(np.linalg.norm(shift), abs=5e-4)


def test_that_without_origins_the_offset_is_taken_before_the_flight(flight_dir, tmp_path):
    # a ULog without ref fields whose estimate runs away for its first 1.5 s (EKF2 initialising,
    # not flagged here): the second before flight.csv's first row (99-100 s) is where the origins
    # are compared, not the log's first second
    t = np.arange(95.0, 111.0, 0.01)
    est, truth = _series(t)
    est[t < 96.5, 2] = 1.4 * (t[t < 96.5] - 95.0)
    write_ulog(tmp_path / "f.ulg", {
        "vehicle_local_position": dict(timestamp=t * 1e6, **dict(zip("xyz", _ned(est)))),
        "vehicle_local_position_groundtruth": dict(timestamp=t * 1e6,
                                                   **dict(zip("xyz", _ned(truth))))})
    ap = read_autopilot_log(tmp_path / "f.ulg")
    data, _ = read_flight_log(flight_dir)
    r = tracking_rmse(data, steady_state_mask(data), ap)
    assert r["truth_origin_from"] is None
    assert r["truth_origin_offset_m"] == pytest.approx(0.2, abs=1e-4)
    assert r["truth_m"] == pytest.approx(0.10, abs=2e-4)


def test_that_ulog_rows_pyulog_reads_carry_the_estimators_validity(tmp_path):
    ap = read_autopilot_log(_sih_ulog(tmp_path / "f.ulg"))
    assert ap.estimate.t_boot_s[0] >= 96.5  # EKF2's not-valid rows are not the estimate
    assert ap.truth.t_boot_s[0] == pytest.approx(96.5, abs=0.02)  # no origin to move it onto


def test_that_geodetic_to_ned_is_metres_on_the_sphere_and_inverts():
    origin = np.array([60.0, 10.0, 100.0])
    pts = origin + np.array([[1e-5, 0, 0], [0, 1e-5, 0], [0, 0, 2.0]])
    ned = geodetic_to_ned_m(pts, origin, 6371000.0)
    step = np.radians(1e-5) * 6371000.0
    np.testing.assert_allclose(ned, [[step, 0, 0], [0, step * np.cos(np.radians(60.0)), 0],
                                     [0, 0, -2.0]], atol=1e-6)
    np.testing.assert_allclose(ned_to_geodetic(ned, origin, 6371000.0), pts, rtol=0, atol=1e-12)


def test_that_the_truth_follows_the_estimators_origin_in_effect():
    r = 6371000.0
    own = np.array([47.0, 8.0, 500.0])
    est = np.array([[np.nan] * 3, [47.0, 8.0, 499.0], [47.0 + np.degrees(1.0 / r), 8.0, 499.0]])
    t_truth = np.array([0.5, 1.5, 2.5, 3.5])
    moved, shift = truth_in_estimate_frame(t_truth, np.zeros((4, 3)), own,
                                           np.array([0.0, 1.0, 3.0]), est, r)
    assert np.isnan(moved[0]).all()  # before the estimator had an origin
    np.testing.assert_allclose(moved[1:], [[0, 0, -1], [0, 0, -1], [-1, 0, -1]], atol=1e-9)
    np.testing.assert_allclose(shift[1:], moved[1:])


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
    block = lines[lines.index(est) - 3: lines.index(truth) + 3]
    assert block[0].startswith("tracking RMSE") and block[-2].startswith("  (truth origin moved")
    assert block[-1] == "  (origins not in the log: the median offset before the flight)"
    assert all(len(ln) <= 80 for ln in block)
    doc = json.loads((flight_dir / "report" / "metrics.json").read_text())
    assert doc["autopilot_log"]["kind"] == "dataflash"


def test_that_report_names_the_logged_origins_it_moved_the_truth_by(flight_dir, tmp_path):
    _sih_ulog(flight_dir / "f.ulg")
    proc = subprocess.run([sys.executable, "-m", "asmc_offboard", "report", str(flight_dir),
                           "--no-plots"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    (truth,) = [ln for ln in lines if ln.startswith("  the simulator's truth")]
    assert truth.split()[3:5] == ["0.1000", "m"]
    i = lines.index(truth)
    assert lines[i + 1].startswith("  (truth origin moved 0.456 m onto the estimator's")
    assert lines[i + 2] == "  (origins from ref_lat/ref_lon/ref_alt of both topics)"
    assert all(len(ln) <= 80 for ln in lines[i - 4: i + 3])


def test_that_a_foreign_autopilot_log_is_one_line(flight_dir, tmp_path):
    bad = tmp_path / "x.ulg"
    bad.write_bytes(b"not a ulog at all")
    proc = subprocess.run([sys.executable, "-m", "asmc_offboard", "report", str(flight_dir),
                           "--no-plots", "--autopilot-log", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert f"{bad}: not a readable PX4 ULog" in proc.stderr
