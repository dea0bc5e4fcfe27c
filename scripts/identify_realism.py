"""Identify the mock's realism numbers (configs/realism.yaml) from real-SITL flight logs.

    .venv/bin/python scripts/identify_realism.py FLIGHT_DIR [FLIGHT_DIR ...] [--truth TLOG]

Each FLIGHT_DIR is an `asmc-offboard fly` log folder (flight.csv with the setpoints and the
autopilot's estimate, flight.tlog, meta.json). It prints, per flight, one JSON object:

* ``telemetry``: the spacing of the samples on the vehicle clock (ms: count);
* ``attitude`` / ``rates``: a pure delay + first-order lag fitted from the setpoint sent (roll /
  pitch / yaw, or body rates at the rates level) to the estimate that came back, per axis
  (grid search, RMS error in the flying phase);
* ``thrust_drag``: the hover thrust and linear drag from a + g e3 = (T / hover) g b3 - k v, least
  squares over the flying phase (velocity differentiated, both sides low-passed alike);
* with ``--truth`` (a truth.tlog recorded beside the flight by scripts/sitl_probe.py --fly: PX4
  SIH HIL_STATE_QUATERNION, ArduPilot SIMSTATE; or, for ArduPilot, the dataflash log that script
  keeps, ``dataflash/*.BIN``: SITL's SIM2 / SIM truth on the autopilot's clock, the exact one):
  the estimate error (estimate - truth) per axis,
  position and velocity on the heading axes (forward, left, up), attitude on roll / pitch / yaw,
  fitted two ways: ``acf``, white + first-order Gauss-Markov from the autocorrelation (with the
  PSD at 0.1, 1 and 5 Hz for the record), and ``psd``, Gauss-Markov + a low-pass + white fitted
  to the Welch PSD over 0.05-5 Hz in log space (what configs/realism.yaml uses: the band the
  50 Hz control loop reacts to).

The same script applied to a mock flight's log checks the model (the numbers should come back).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
from realism_fit import (
    first_order,
    fit_delay_lag,
    flying,
    gauss_markov,
    gm_psd_fit,
    intervals,
    position_motion_terms,
    response,
    thrust_drag,
)


def load_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    cols = {}
    for i, name in enumerate(head):
        try:
            cols[name] = np.array([float(r[i]) if r[i] not in ("", "nan") else np.nan
                                   for r in body])
        except ValueError:
            continue
    return cols


def _quat_to_euler(q0, q1, q2, q3):
    roll = np.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 ** 2 + q2 ** 2))
    pitch = np.arcsin(np.clip(2 * (q0 * q2 - q3 * q1), -1, 1))
    yaw = np.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 ** 2 + q3 ** 2))
    return roll, pitch, yaw


def read_estimate(tlog: Path) -> dict[str, np.ndarray]:
    """LOCAL_POSITION_NED and ATTITUDE_QUATERNION of the autopilot (sys 1, comp 1) as NED/FRD."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog), dialect="common")
    lp, att = [], []
    while True:
        msg = m.recv_match(type=["LOCAL_POSITION_NED", "ATTITUDE_QUATERNION"])
        if msg is None:
            break
        if msg.get_srcSystem() != 1 or msg.get_srcComponent() != 1:
            continue
        if msg.get_type() == "LOCAL_POSITION_NED":
            lp.append((msg.time_boot_ms / 1e3, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz,
                       msg._timestamp))
        else:
            att.append((msg.time_boot_ms / 1e3, *_quat_to_euler(msg.q1, msg.q2, msg.q3, msg.q4)))
    lp_a, att_a = np.array(lp), np.array(att)
    # the recorder's wall clock -> the autopilot's boot clock (for a truth without timestamps)
    slope, icpt = np.polyfit(lp_a[:, 7] - lp_a[0, 7], lp_a[:, 0], 1)
    return {"t_pos": lp_a[:, 0], "pos": lp_a[:, 1:4], "vel": lp_a[:, 4:7],
            "t_att": att_a[:, 0], "att": att_a[:, 1:4],
            "wall_to_boot": lambda w: icpt + slope * (w - lp_a[0, 7])}


def read_truth(tlog: Path, wall_to_boot) -> dict[str, np.ndarray]:
    """The simulator's truth, timed by the recorder's wall clock mapped to the autopilot's boot
    clock through the estimate recorded beside it: PX4 SIH's HIL_STATE_QUATERNION (its time_usec
    is 0) or ArduPilot's SIMSTATE (no time field, no height or velocity: those come back NaN)."""
    from pymavlink import mavutil
    m = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    rows = []
    lat0 = lon0 = alt0 = None
    nan = float("nan")
    while True:
        msg = m.recv_match(type=["HIL_STATE_QUATERNION", "SIMSTATE"])
        if msg is None:
            break
        sim = msg.get_type() == "SIMSTATE"
        lat, lon = msg.lat * 1e-7, (msg.lng if sim else msg.lon) * 1e-7
        alt = nan if sim else msg.alt * 1e-3
        if lat0 is None:
            lat0, lon0, alt0 = lat, lon, alt
        north = math.radians(lat - lat0) * 6378137.0
        east = math.radians(lon - lon0) * 6378137.0 * math.cos(math.radians(lat0))
        if sim:
            euler = (msg.roll, msg.pitch, msg.yaw)
            vel = (nan, nan, nan)
        else:
            euler = _quat_to_euler(*msg.attitude_quaternion)
            vel = (msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0)
        rows.append((float(wall_to_boot(msg._timestamp)), north, east, -(alt - alt0), *vel,
                     *euler))
    a = np.array(rows)
    return {"t": a[:, 0], "pos": a[:, 1:4], "vel": a[:, 4:7], "att": a[:, 7:10]}


def read_truth_dataflash(binlog: Path) -> dict[str, np.ndarray]:
    """ArduPilot SITL's truth from its own dataflash log (scripts/sitl_probe.py --fly keeps it):
    SIM2 (position from home and velocity, NED, doubles, every scheduler tick) and SIM (the
    attitude quaternion), both stamped with AP_HAL::micros64, the clock LOCAL_POSITION_NED's and
    ATTITUDE_QUATERNION's time_boot_ms are read from: no wall-clock mapping, no quantisation."""
    from pymavlink import DFReader
    log = DFReader.DFReader_binary(str(binlog))
    pos, att = [], []
    while True:
        msg = log.recv_match(type=["SIM2", "SIM"])
        if msg is None:
            break
        if msg.get_type() == "SIM2":
            pos.append((msg.TimeUS * 1e-6, msg.PN, msg.PE, msg.PD, msg.VN, msg.VE, msg.VD))
        else:
            att.append((msg.TimeUS * 1e-6, *_quat_to_euler(msg.Q1, msg.Q2, msg.Q3, msg.Q4)))
    p, a = np.array(pos), np.array(att)
    # SIM is logged with the EKF (10-50 Hz): put the attitude on SIM2's time base
    euler = np.stack([np.interp(p[:, 0], a[:, 0], np.unwrap(a[:, 1 + i]) if i == 2 else a[:, 1 + i])
                      for i in range(3)], axis=1)
    return {"t": p[:, 0], "pos": p[:, 1:4], "vel": p[:, 4:7], "att": euler}


def estimate_error(flight_tlog: Path, truth_tlog: Path) -> dict[str, dict]:
    est = read_estimate(flight_tlog)
    tru = (read_truth_dataflash(truth_tlog) if truth_tlog.suffix.upper() == ".BIN"
           else read_truth(truth_tlog, est["wall_to_boot"]))
    dt = 0.02
    out: dict[str, dict] = {}
    t0 = max(est["t_pos"][0], tru["t"][0]) + 1.0
    t1 = min(est["t_pos"][-1], tru["t"][-1]) - 1.0
    # only while flying (the estimate's height, 0.5 m above its lowest)
    tg = np.arange(t0, t1, dt)
    alt = -np.interp(tg, est["t_pos"], est["pos"][:, 2])
    tg = tg[alt > alt.min() + 0.5]
    if len(tg) < 500:
        return {"error": "too few airborne samples with truth"}
    tg = np.arange(tg[0], tg[-1], dt)
    yaw = np.interp(tg, tru["t"], np.unwrap(tru["att"][:, 2]))
    c, s = np.cos(yaw), np.sin(yaw)
    for key, tk in (("pos", "t_pos"), ("vel", "t_pos")):
        if not np.isfinite(tru[key][:, 0]).all():
            continue  # ArduPilot's SIMSTATE has no velocity
        d = np.stack([np.interp(tg, est[tk], est[key][:, i])
                      - np.interp(tg, tru["t"], tru[key][:, i]) for i in range(3)])
        # NED -> heading axes (forward, left, up)
        fwd = c * d[0] + s * d[1]
        left = -(-s * d[0] + c * d[1])
        up = -d[2]
        name = "pos_m" if key == "pos" else "vel_m_s"
        out[name] = {ax: {"acf": gauss_markov(v, dt), "psd": gm_psd_fit(v, dt)}
                     for ax, v in zip(("forward", "left", "up"), (fwd, left, up))
                     if np.isfinite(v).all()}
        if not np.isfinite(tru["vel"][:, 0]).all():
            continue
        # "psd_std": the fit the mock's low-passed process reproduces (its std is the measured
        # one; up to 3 Hz, above which ArduPilot's error is below 1e-8 m^2/Hz but for SITL's
        # 5 Hz GPS line); for the position after taking out the part that follows the true
        # motion, ``lag_s`` and ``accel_s2`` (error = -lag_s * v + accel_s2 * a; horizontal
        # only: the climb is at constant speed and the height error < 1 cm)
        tv = np.stack([np.interp(tg, tru["t"], tru["vel"][:, i]) for i in range(3)])
        ta = np.stack([first_order(np.gradient(x, dt), 0.1, dt) for x in tv])
        heading = [(c * q[0] + s * q[1], -(-s * q[0] + c * q[1]), -q[2]) for q in (tv, ta)]
        for i, (ax, v) in enumerate(zip(("forward", "left", "up"), (fwd, left, up))):
            if key == "pos" and ax != "up":
                hv, ha = heading[0][i], heading[1][i]
                lag, acc = position_motion_terms(v, hv, ha)
                out[name][ax].update(lag_s=round(lag, 4), accel_s2=round(acc, 4))
                v = v + lag * hv - acc * ha
            out[name][ax]["psd_std"] = gm_psd_fit(v, dt, f_hi=3.0, realised_std=True,
                                                  smooth_max_s=5.0)
    att = {}
    for i, ax in enumerate(("roll", "pitch", "yaw")):
        ue = np.unwrap(est["att"][:, i]) if i == 2 else est["att"][:, i]
        ut = np.unwrap(tru["att"][:, i]) if i == 2 else tru["att"][:, i]
        d = np.interp(tg, est["t_att"], ue) - np.interp(tg, tru["t"], ut)
        d = (d + math.pi) % (2 * math.pi) - math.pi
        # NED/FRD -> ENU/FLU: roll keeps its sign, pitch and yaw flip
        d = d if i == 0 else -d
        att[ax] = {"acf": gauss_markov(d, dt), "psd": gm_psd_fit(d, dt),
                   "psd_std": gm_psd_fit(d, dt, f_hi=3.0, realised_std=True, smooth_max_s=5.0)}
    out["att_rad"] = att
    return out


def replay_on_mock(folder: Path, realism: bool = True, realism_path: Path | None = None) -> dict:
    """Replay a real flight's setpoints (attitude or body rates, thrust; held between samples as
    the autopilot holds them) open loop through the mock's physics and realism model, sample the
    mock's estimate at the real sample times and fit the same responses: the model is right when
    they come back as the real flight's."""
    from sitl_mock.cli import bundled_configs
    from sitl_mock.options import MockOptions
    from sitl_mock.vehicle import build_autopilot

    f = load_csv(folder / "flight.csv")
    meta = json.loads((folder / "meta.json").read_text())
    configs = bundled_configs()  # what sitl-mock flies; --realism names another realism file
    if realism_path is not None:
        configs["realism_path"] = realism_path
    opts = MockOptions(**configs, autopilot=meta["autopilot"], realism=realism)
    ap, sim, _ = build_autopilot(opts)
    m = flying(f)
    t = f["t_boot_s"][m]
    sim.reset(pos_enu_m=(0.0, 0.0, 50.0), yaw_rad=float(f["yaw_rad"][m][0]))
    rates = meta.get("level") == "rates"
    cols = ([f"rate_cmd_{a}_rad_s" for a in ("roll", "pitch", "yaw")] if rates
            else [f"{a}_sp_rad" for a in ("roll", "pitch")] + ["yaw_cmd_rad"])
    u = np.stack([f[c][m] for c in cols], axis=1)
    thrust = f["thrust_norm"][m]
    tick = opts.tick_s
    est = []
    for i in range(len(t) - 1):
        thrust_n = ap.thrust_norm_to_n(float(thrust[i]))
        if rates:
            sim.command_body_rates(u[i], thrust_n)
        else:
            sim.command_attitude(float(u[i, 0]), float(u[i, 1]), float(u[i, 2]), thrust_n)
        n = max(1, round((t[i + 1] - t[i]) / tick))
        for _ in range(n):
            sim.advance(tick)
        st = sim.state()
        est.append((*st.euler_rad, *st.body_rates_flu_rad_s))
    e = np.array(est)
    tt = t[1:]
    out: dict = {"flight": str(folder), "mock": "realistic" if realism else "ideal"}
    for j, axis in enumerate(("roll", "pitch", "yaw")):
        if rates:
            out.setdefault("rates", {})[axis] = fit_delay_lag(tt, u[:-1, j], e[:, 3 + j])
        elif axis != "yaw":
            out.setdefault("attitude", {})[axis] = fit_delay_lag(tt, u[:-1, j], e[:, j])
    return out


def identify(folder: Path, truth: Path | None) -> dict:
    f = load_csv(folder / "flight.csv")
    meta = json.loads((folder / "meta.json").read_text()) if (folder / "meta.json").exists() else {}
    res = {"flight": str(folder), "autopilot": meta.get("autopilot"), "level": meta.get("level"),
           "telemetry_ms": intervals(f), **response(f), "thrust_drag": thrust_drag(f)}
    if truth is not None:
        res["estimate_error"] = estimate_error(folder / "flight.tlog", truth)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("flights", nargs="+", type=Path)
    ap.add_argument("--truth", type=Path, default=None,
                    help="truth.tlog, or ArduPilot's dataflash .BIN, beside the (one) flight")
    ap.add_argument("--replay", choices=("realistic", "ideal"), default=None,
                    help="replay each flight's setpoints through the mock and fit its response")
    ap.add_argument("--realism", type=Path, default=None, help="realism file for --replay")
    a = ap.parse_args(argv)
    for folder in a.flights:
        if a.replay is not None:
            res = replay_on_mock(folder, a.replay == "realistic", a.realism)
        else:
            res = identify(folder, a.truth)
        print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())