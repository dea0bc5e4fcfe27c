"""Tracking, effort and chattering metrics of docs/model.md#metrics, from time series (no I/O).

Inputs are uniformly sampled series: t [s] (n,), position error e (n, 3) [m], control u (n, k).
The steady-state window is t ≥ steady_state_from_s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

AXES = ("x", "y", "z")
U_NAMES = ("u1_thrust_n", "u2_roll_n_m", "u3_pitch_n_m", "u4_yaw_n_m")
CHATTER_CUTOFF_HZ = 5.0


@dataclass(frozen=True)
class AxisTracking:
    rmse_m: float
    iae_m_s: float
    ise_m2_s: float
    itae_m_s2: float
    max_abs_m: float
    ss_mean_abs_m: float
    ss_rmse_m: float
    overshoot_pct: float | None = None
    settling_time_s: float | None = None


@dataclass(frozen=True)
class ControlEffort:
    effort: float            # ∫u² dt
    tv: float                # Σ|u[k+1] − u[k]|
    tv_per_s: float
    hf_power_fraction: float  # share of the steady-state signal's power above 5 Hz
    ss_peak_to_peak: float


@dataclass(frozen=True)
class Metrics:
    dt_s: float
    steady_state_from_s: float
    axes: dict[str, AxisTracking]
    ss_rmse_3d_m: float          # RMSE of the 3-D error norm in the steady-state window
    rmse_3d_m: float
    controls: dict[str, ControlEffort]

    def to_dict(self) -> dict:
        return asdict(self)


def _integral(y: np.ndarray, dt: float) -> float:
    return float(np.sum(y) * dt)


def step_response(t: np.ndarray, y: np.ndarray, y0: float, y_final: float,
                  band: float = 0.02) -> tuple[float, float]:
    """(overshoot [% of the step], 2 % settling time [s]) of y stepping from y0 to y_final."""
    step = y_final - y0
    if abs(step) < 1e-12:
        return 0.0, 0.0
    normalized = (y - y0) / step
    overshoot = max(0.0, float(np.max(normalized) - 1.0) * 100.0)
    outside = np.nonzero(np.abs(normalized - 1.0) > band)[0]
    if outside.size == 0:
        return overshoot, 0.0
    if outside[-1] == len(t) - 1:
        return overshoot, float("inf")
    return overshoot, float(t[outside[-1] + 1] - t[0])


def hf_power_fraction(u: np.ndarray, dt: float, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> float:
    """Fraction of the (mean-removed) signal's power at frequencies above cutoff_hz."""
    x = u - np.mean(u)
    if x.size < 4:
        return 0.0
    p = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, dt)
    total = float(np.sum(p[1:]))
    if total <= 0.0:
        return 0.0
    return float(np.sum(p[f > cutoff_hz]) / total)


def control_effort(u: np.ndarray, dt: float, ss_mask: np.ndarray) -> ControlEffort:
    tv = float(np.sum(np.abs(np.diff(u))))
    duration = max(dt * (u.size - 1), dt)
    ss = u[ss_mask]
    return ControlEffort(
        effort=_integral(u**2, dt), tv=tv, tv_per_s=tv / duration,
        hf_power_fraction=hf_power_fraction(ss, dt) if ss.size else 0.0,
        ss_peak_to_peak=float(np.ptp(ss)) if ss.size else 0.0)


def compute(t: np.ndarray, err: np.ndarray, u: np.ndarray, dt: float, steady_state_from_s: float,
            setpoint_from: np.ndarray | None = None, setpoint_to: np.ndarray | None = None,
            position: np.ndarray | None = None) -> Metrics:
    """All §5 metrics. Give setpoint_from/to and position for step responses (scenario A)."""
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    ss = t >= steady_state_from_s - 1e-9
    axes = {}
    for j, name in enumerate(AXES):
        e = err[:, j]
        ae = np.abs(e)
        over = settle = None
        if setpoint_from is not None and setpoint_to is not None and position is not None:
            over, settle = step_response(t, position[:, j], setpoint_from[j], setpoint_to[j])
        axes[name] = AxisTracking(
            rmse_m=float(np.sqrt(np.mean(e**2))), iae_m_s=_integral(ae, dt),
            ise_m2_s=_integral(e**2, dt), itae_m_s2=_integral(t * ae, dt),
            max_abs_m=float(np.max(ae)),
            ss_mean_abs_m=float(np.mean(ae[ss])) if ss.any() else float("nan"),
            ss_rmse_m=float(np.sqrt(np.mean(e[ss] ** 2))) if ss.any() else float("nan"),
            overshoot_pct=over, settling_time_s=settle)
    norm2 = np.sum(err**2, axis=1)
    controls = {U_NAMES[k] if k < len(U_NAMES) else f"u{k + 1}": control_effort(u[:, k], dt, ss)
                for k in range(u.shape[1])}
    return Metrics(dt_s=dt, steady_state_from_s=steady_state_from_s, axes=axes,
                   ss_rmse_3d_m=float(np.sqrt(np.mean(norm2[ss]))) if ss.any() else float("nan"),
                   rmse_3d_m=float(np.sqrt(np.mean(norm2))), controls=controls)


def table(rows: dict[str, Metrics]) -> str:
    """A plain-text table: one block per controller, one line per axis."""
    lines = []
    head = (f"{'controller':<10} {'axis':<4} {'RMSE m':>9} {'IAE m s':>9} {'max|e| m':>9} "
            f"{'ss|e| m':>9} {'ctrl TV':>11} {'effort':>11} {'OS %':>7} {'Ts2% s':>7}")
    lines.append(head)
    lines.append("-" * len(head))
    for name, m in rows.items():
        ctrl = list(m.controls.values())
        for j, axis in enumerate(AXES):
            a = m.axes[axis]
            c = ctrl[0] if j == 2 else (ctrl[2] if j == 0 else ctrl[1])
            os_ = "" if a.overshoot_pct is None else f"{a.overshoot_pct:7.2f}"
            ts = "" if a.settling_time_s is None else f"{a.settling_time_s:7.2f}"
            lines.append(f"{name:<10} {axis:<4} {a.rmse_m:9.4f} {a.iae_m_s:9.4f} "
                         f"{a.max_abs_m:9.4f} {a.ss_mean_abs_m:9.4f} {c.tv:11.4g} "
                         f"{c.effort:11.4g} {os_:>7} {ts:>7}")
        lines.append(f"{name:<10} {'3d':<4} {m.rmse_3d_m:9.4f} {'':>9} {'':>9} "
                     f"{m.ss_rmse_3d_m:9.4f}  (ss RMSE, 3-D norm; thrust TV {ctrl[0].tv:.4g} N)")
    lines.append("ctrl TV/effort columns: x→u3 (pitch torque), y→u2 (roll torque), z→u1 (thrust)")
    return "\n".join(lines)
