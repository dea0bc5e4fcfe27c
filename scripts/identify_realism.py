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

G = 9.80665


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


def intervals(f: dict[str, np.ndarray]) -> dict[str, int]:
    dt = np.round(np.diff(f["t_boot_s"]) * 1000.0).astype(int)
    vals, counts = np.unique(dt, return_counts=True)
    return {str(v): int(c) for v, c in zip(vals, counts) if c >= 3}


def _uniform(t, *series, dt=0.004):
    tu = np.arange(t[0], t[-1], dt)
    return tu, [np.interp(tu, t, s) for s in series]


def first_order(u: np.ndarray, tau: float, dt: float) -> np.ndarray:
    y = np.empty_like(u)
    a = 1.0 - math.exp(-dt / tau) if tau > 0 else 1.0
    acc = u[0]
    for i, v in enumerate(u):
        acc += a * (v - acc)
        y[i] = acc
    return y


def fit_delay_lag(t, u, y, dt=0.004, max_delay_s=0.3, taus=None) -> dict[str, float]:
    """Pure delay d + first-order lag tau from u to y: grid search on the RMS error."""
    taus = taus if taus is not None else np.arange(0.004, 0.4, 0.004)
    _, (uu, yu) = _uniform(t, u, y, dt=dt)
    uu, yu = uu - np.mean(uu), yu - np.mean(yu)
    best = (np.inf, 0.0, 0.0)
    nd = int(max_delay_s / dt)
    for tau in taus:
        yf = first_order(uu, tau, dt)
        for k in range(0, nd + 1, 2):
            e = yu[k:] - yf[: len(yf) - k]
            rms = float(np.sqrt(np.mean(e ** 2)))
            if rms < best[0]:
                best = (rms, k * dt, float(tau))
    fit_rms, delay, tau = best
    return {"delay_s": round(delay, 3), "time_constant_s": round(tau, 3),
            "rms_fit": round(fit_rms, 5), "rms_signal": round(float(np.std(yu)), 5)}


def flying(f: dict[str, np.ndarray]) -> np.ndarray:
    """Rows of the trajectory segments (the mission's steady part, off the ground)."""
    m = np.isfinite(f["pos_z_m"]) & (f["pos_z_m"] > 0.3)
    if "segment" in f:
        m &= f["segment"] >= 1
    return m


def response(f: dict[str, np.ndarray]) -> dict[str, dict]:
    m = flying(f)
    t = f["t_boot_s"][m]
    out = {}
    for axis in ("roll", "pitch", "yaw"):
        sp = f.get(f"{axis}_sp_rad", f.get(f"{axis}_cmd_rad"))
        if sp is not None and np.isfinite(sp[m]).all():
            y = np.unwrap(f[f"{axis}_rad"][m]) if axis == "yaw" else f[f"{axis}_rad"][m]
            u = np.unwrap(sp[m]) if axis == "yaw" else sp[m]
            out.setdefault("attitude", {})[axis] = fit_delay_lag(t, u, y)
        rc = f.get(f"rate_cmd_{axis}_rad_s")
        if rc is not None and np.isfinite(rc[m]).all():
            out.setdefault("rates", {})[axis] = fit_delay_lag(t, rc[m], f[f"rate_{axis}_rad_s"][m])
    return out


def _lowpass(x, dt, tau=0.1):
    return first_order(x, tau, dt)


def thrust_drag(f: dict[str, np.ndarray]) -> dict[str, float]:
    """Hover thrust h and linear drag k: a + g e3 = (T g / h) b3 - k v (ENU)."""
    m = flying(f)
    t = f["t_boot_s"][m]
    dt = 0.004
    cols = [f[c][m] for c in ("vel_x_m_s", "vel_y_m_s", "vel_z_m_s", "roll_rad", "pitch_rad",
                              "yaw_rad", "thrust_norm")]
    cols[5] = np.unwrap(cols[5])
    _, (vx, vy, vz, r, p, y, th) = _uniform(t, *cols, dt=dt)
    v = np.stack([vx, vy, vz])
    b3 = np.stack([np.cos(r) * np.sin(p) * np.cos(y) + np.sin(r) * np.sin(y),
                   np.cos(r) * np.sin(p) * np.sin(y) - np.sin(r) * np.cos(y),
                   np.cos(r) * np.cos(p)])
    vf = np.stack([_lowpass(c, dt) for c in v])
    acc = np.gradient(vf, dt, axis=1)
    lhs = acc + np.array([[0.0], [0.0], [G]])
    reg_t = np.stack([_lowpass(c, dt) for c in (th * b3 * G)])
    A = np.stack([reg_t.ravel(), -vf.ravel()], axis=1)
    sol, *_ = np.linalg.lstsq(A, lhs.ravel(), rcond=None)
    inv_h, k = sol
    resid = lhs.ravel() - A @ sol
    return {"hover_norm": round(1.0 / inv_h, 4), "drag_1_s": round(float(k), 3),
            "residual_rms_m_s2": round(float(np.std(resid)), 3)}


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


def gauss_markov(e: np.ndarray, dt: float, max_lag_s: float = 5.0) -> dict[str, float]:
    """white + first-order Gauss-Markov fitted to the autocorrelation of e (mean removed)."""
    e = e - np.mean(e)
    n = len(e)
    spec = np.fft.rfft(e, 2 * n)
    acf = np.fft.irfft(spec * np.conj(spec))[:n] / np.arange(n, 0, -1)
    r0 = acf[0]
    kmax = min(int(max_lag_s / dt), n // 4)
    lags = np.arange(1, kmax)
    r = acf[1:kmax]
    ok = r > 0.05 * r0
    if ok.sum() < 3:
        return {"sigma": 0.0, "tau_s": dt, "white": round(float(math.sqrt(r0)), 5)}
    # stop at the first lag where the ACF falls below 5 % (the fit is for the decaying part)
    stop = int(np.argmin(ok)) if not ok.all() else len(ok)
    lags, r = lags[:stop], r[:stop]
    slope, icpt = np.polyfit(lags * dt, np.log(r), 1)
    tau = -1.0 / slope if slope < 0 else max_lag_s
    sig2 = min(math.exp(icpt), r0)
    freqs = np.fft.rfftfreq(n, dt)
    psd = (np.abs(np.fft.rfft(e)) ** 2) * dt / n * 2.0

    def band(fc: float) -> float:
        sel = (freqs > fc / 1.5) & (freqs < fc * 1.5)
        return float(np.mean(psd[sel])) if sel.any() else float("nan")

    # the low-pass after the Gauss-Markov process from the PSD's fall from 1 to 5 Hz: a first-
    # order process falls by ((1 + (2 pi 5 tau)^2) / (1 + (2 pi tau)^2)); the rest is the smoothing
    p1, p5 = band(1.0), band(5.0)
    gm_fall = (1 + (2 * math.pi * 5 * tau) ** 2) / (1 + (2 * math.pi * tau) ** 2)
    extra = (p1 / p5) / gm_fall if p5 > 0 else 1.0
    w1, w5 = 2 * math.pi, 2 * math.pi * 5
    smooth = math.sqrt(max(extra - 1.0, 0.0) / max(w5 ** 2 - extra * w1 ** 2, 1e-9))
    return {"sigma": round(math.sqrt(sig2), 5), "tau_s": round(float(tau), 3),
            "white": round(math.sqrt(max(r0 - sig2, 0.0)), 5), "smooth_s": round(smooth, 3),
            "psd_0.1_1_5_hz": [f"{band(x):.3g}" for x in (0.1, 1.0, 5.0)]}


def gm_psd_fit(e: np.ndarray, dt: float, f_lo: float = 0.05, f_hi: float = 5.0,
               realised_std: bool = False, smooth_max_s: float = 1.0) -> dict:
    """Gauss-Markov correlation time tau_s, low-pass smooth_s and white std fitted to the Welch
    PSD of e in log space over [f_lo, f_hi] Hz (the band a 50 Hz position loop reacts to), with
    the process's std held at the error's measured std (so the variance is the log's too).

    ``realised_std=False`` (the fit of the first numbers, 2026-12-14/15) holds the Gauss-Markov
    std ``sigma`` at it, before the low-pass, so the low-passed process the mock draws has the
    smaller std sigma * sqrt(tau / (tau + smooth)); ``True`` holds the low-passed process's std at
    the measured one (``sigma`` is then the larger std before the low-pass that gives it)."""
    from scipy.optimize import least_squares
    from scipy.signal import welch

    e = e - np.mean(e)
    var = float(np.var(e))
    f, p = welch(e, fs=1.0 / dt, nperseg=min(len(e), 1024))
    sel = (f >= f_lo) & (f <= f_hi)
    f, p = f[sel], p[sel]
    wf = 2 * np.pi * f

    def parts(x):
        tau, sm, w = np.exp(x)
        sig2 = max(var - w ** 2, 1e-12)
        if realised_std:
            sig2 *= (tau + sm) / tau
        return sig2, tau, sm, w

    def model(x):
        sig2, tau, sm, w = parts(x)
        return 4 * sig2 * tau / (1 + (wf * tau) ** 2) / (1 + (wf * sm) ** 2) + 2 * w ** 2 * dt

    x0 = np.log([1.0, 0.02, math.sqrt(var) * 0.05 + 1e-9])
    r = least_squares(lambda x: np.log(model(x)) - np.log(p), x0,
                      bounds=(np.log([0.02, 1e-3, 1e-9]),
                              np.log([60.0, smooth_max_s, math.sqrt(var) + 2e-9])))
    sig2, tau, sm, w = parts(r.x)
    return {"sigma": round(math.sqrt(sig2), 5), "tau_s": round(float(tau), 3),
            "smooth_s": round(float(sm), 3), "white": round(float(w), 5),
            "log_psd_rms": round(float(np.sqrt(np.mean(r.fun ** 2))), 3)}


def position_motion_terms(err: np.ndarray, true_vel: np.ndarray,
                          true_acc: np.ndarray) -> tuple[float, float]:
    """The part of a position estimate's error that follows the true motion: least squares
    err = -lag_s * true_vel + accel_s2 * true_acc + rest (means removed); (lag_s, accel_s2)."""
    X = np.stack([true_vel - np.mean(true_vel), true_acc - np.mean(true_acc)], axis=1)
    coef, *_ = np.linalg.lstsq(X, err - np.mean(err), rcond=None)
    return -float(coef[0]), float(coef[1])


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
