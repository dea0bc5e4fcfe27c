"""The fits scripts/identify_realism.py applies to flight logs, as pure functions of arrays (no
files): the delay + first-order lag of a response, the hover thrust and drag, the Gauss-Markov
error models (autocorrelation and Welch-PSD fits) and the estimate error's motion terms.
tests/mock/test_realism.py checks them on synthetic data with known answers."""

from __future__ import annotations

import math

import numpy as np

G = 9.80665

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
