"""How a flight met each disturbance of its mission: metrics around mission events (no I/O).

An *event* is a mission action the autopilot accepted (meta.json ``actions``, docs/campaign.md),
at its ``ack_s`` (else ``sent_s``) on the mission clock of flight.csv's ``t_mission_s``. Around
each event, on the 3-D position error norm |e| [m] (flight.csv ``err_*_m``, or ref − pos):

- the *after-window* runs from the event to the first of: ``after_s`` later (default 10 s), the
  last sample before the next event, the end of the mission segment the event fell in, the last sample;
- the *before-window* is the ``before_s`` (default 5 s) before the event (cut at the previous
  event);
- peak deviation: max |e| in the after-window;
- RMSE before / after: sqrt(mean |e|²) over each window;
- recovery: the band is max(``band_min_m`` = 0.05 m, ``band_rmse_factor`` = 2 × RMSE before);
  the recovery time is the first time (since the event) from which |e| stays within the band
  for at least ``hold_s`` = 1 s inside the after-window; None when it never does (0 when |e|
  never left the band);
- thrust chattering (SPEC §5, after-window): total variation per second Σ|u[k+1] − u[k]| / T
  and the fraction of the signal's power above 5 Hz, of the detrended, Hann-windowed signal
  resampled at its median sample interval (telemetry arrives at uneven times);
- adaptive gains: the mean of Γ̂ and Ĉ per outer axis over the ``gain_window_s`` = 2 s before
  the event and over the last 2 s of the after-window (NaN where the controller has none).

Every series is given as numpy arrays over the same sample times t [s] (strictly increasing).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from asmc_offboard.sim.metrics import CHATTER_CUTOFF_HZ, hf_power_fraction

AXES = ("x", "y", "z")
# the controllers that have no adaptive estimates to report (their Γ̂ / Ĉ columns are NaN or 0)
NON_ADAPTIVE = frozenset({"pid", "autopilot"})


@dataclass(frozen=True)
class Windows:
    """Window lengths and the recovery band of the event metrics (seconds, metres)."""

    after_s: float = 10.0
    before_s: float = 5.0
    hold_s: float = 1.0
    band_min_m: float = 0.05
    band_rmse_factor: float = 2.0
    gain_window_s: float = 2.0
    cutoff_hz: float = CHATTER_CUTOFF_HZ

    def __post_init__(self) -> None:
        for name in ("after_s", "before_s", "hold_s", "gain_window_s", "cutoff_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: must be a positive number")
        if not (self.band_min_m >= 0 and self.band_rmse_factor >= 0):
            raise ValueError("band_min_m and band_rmse_factor must be >= 0")


@dataclass(frozen=True)
class Event:
    """One accepted mission action: when it took effect on the mission clock [s]."""

    index: int
    kind: str
    what: str
    t_s: float


@dataclass(frozen=True)
class Chatter:
    """Chattering of one control signal over the after-window (SPEC §5)."""

    signal: str               # the column it was measured on (thrust_norm, motor_out_mean)
    tv_per_s: float           # Σ|u[k+1] − u[k]| / window length [signal unit / s]
    hf_fraction: float        # share of the power above cutoff_hz, in [0, 1]


@dataclass(frozen=True)
class EventMetrics:
    """The metrics of one event (see the module docstring for the exact definitions)."""

    event: Event
    window_s: tuple[float, float]      # the after-window [t0, t1] on the mission clock
    window_end: str                    # why it ends there: after_s, next_event, segment_end, log_end
    peak_m: float
    rmse_before_m: float
    rmse_after_m: float
    band_m: float
    recovery_s: float | None
    thrust: Chatter | None             # on the thrust we command, else the motors' mean
    motors: Chatter | None             # on motor_out_mean, for every controller, when logged
    gamma_hat_before: tuple[float, float, float] = (math.nan,) * 3
    gamma_hat_after: tuple[float, float, float] = (math.nan,) * 3
    c_hat_before: tuple[float, float, float] = (math.nan,) * 3
    c_hat_after: tuple[float, float, float] = (math.nan,) * 3
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def recovered(self) -> bool:
        return self.recovery_s is not None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["recovered"] = self.recovered
        return d


def events_from_actions(actions: Sequence[dict]) -> list[Event]:
    """The accepted actions of meta.json ``actions`` as events, in time order; an action without
    a time (never sent) is no event."""
    out = []
    for a in actions:
        if a.get("result") != "accepted":
            continue
        t = a.get("ack_s") if a.get("ack_s") is not None else a.get("sent_s")
        if t is None or not math.isfinite(float(t)):
            continue
        out.append(Event(int(a.get("index", len(out))), str(a.get("kind", "?")),
                         str(a.get("what", "?")), float(t)))
    return sorted(out, key=lambda e: e.t_s)


def rms(y: np.ndarray) -> float:
    """sqrt(mean(y²)) over the finite samples; NaN when there are none."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    return float(np.sqrt(np.mean(y**2))) if y.size else math.nan


def recovery_time(t: np.ndarray, e: np.ndarray, t0: float, t1: float, band: float,
                  hold_s: float) -> float | None:
    """First time since t0 from which e stays <= band for >= hold_s, within [t0, t1]; None when
    it never does. A sample outside the band (or NaN) breaks a run."""
    m = (t >= t0) & (t <= t1)
    ts, es = t[m], e[m]
    if ts.size == 0:
        return None
    inside = np.isfinite(es) & (es <= band)
    start = None
    for k in range(ts.size):
        if not inside[k]:
            start = None
            continue
        if start is None:
            start = ts[k]
        if ts[k] - start >= hold_s - 1e-9:
            return float(start - t0)
    return None


def resample(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """y on a uniform grid at the median sample interval of t (linear interpolation), and the
    interval [s]; NaN samples are dropped first."""
    ok = np.isfinite(y) & np.isfinite(t)
    t, y = t[ok], y[ok]
    if t.size < 2:
        return y, math.nan
    dt = float(np.median(np.diff(t)))
    if dt <= 0:
        return y, math.nan
    grid = np.arange(t[0], t[-1] + 1e-12, dt)
    return np.interp(grid, t, y), dt


def hf_fraction(t: np.ndarray, y: np.ndarray, cutoff_hz: float = CHATTER_CUTOFF_HZ) -> float:
    """Share of the power of y above cutoff_hz: resampled uniformly, linear trend removed,
    Hann-windowed, then metrics.hf_power_fraction (SPEC §5); 0 for a signal that is its trend
    (round-off only). NaN with fewer than 8 samples."""
    u, dt = resample(np.asarray(t, float), np.asarray(y, float))
    if u.size < 8 or not math.isfinite(dt):
        return math.nan
    k = np.arange(u.size)
    x = u - np.polyval(np.polyfit(k, u, 1), k)
    if np.sqrt(np.mean(x**2)) <= 1e-9 * (1.0 + np.max(np.abs(u))):
        return 0.0   # nothing but its trend (a constant, a ramp): no power to share out
    return hf_power_fraction(x * np.hanning(u.size), dt, cutoff_hz)


def tv_per_s(t: np.ndarray, y: np.ndarray) -> float:
    """Σ|y[k+1] − y[k]| over the finite samples, per second of their span; NaN if < 2."""
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size < 2 or t[-1] <= t[0]:
        return math.nan
    return float(np.sum(np.abs(np.diff(y))) / (t[-1] - t[0]))


def chatter(t: np.ndarray, y: np.ndarray | None, signal: str, mask: np.ndarray,
            cutoff_hz: float) -> Chatter | None:
    if y is None or not np.isfinite(y[mask]).any():
        return None
    return Chatter(signal, tv_per_s(t[mask], y[mask]), hf_fraction(t[mask], y[mask], cutoff_hz))


def _means(t: np.ndarray, g: np.ndarray | None, t0: float, t1: float) -> tuple[float, ...]:
    if g is None:
        return (math.nan,) * 3
    m = (t >= t0) & (t <= t1)
    out = []
    for j in range(3):
        col = g[m, j]
        col = col[np.isfinite(col)]
        out.append(float(np.mean(col)) if col.size else math.nan)
    return tuple(out)


@dataclass(frozen=True)
class Series:
    """A flight's series for the event metrics, all over t_s (n,)."""

    t_s: np.ndarray
    err_m: np.ndarray                    # |e| 3-D position error norm [m]
    segment: np.ndarray | None = None    # mission segment index per sample
    thrust_norm: np.ndarray | None = None
    motor_out_mean: np.ndarray | None = None
    gamma_hat: np.ndarray | None = None  # (n, 3) outer Γ̂ x y z; None: the controller has none
    c_hat: np.ndarray | None = None      # (n, 3) outer Ĉ x y z


def _window_end(s: Series, ev: Event, next_t: float | None, w: Windows) -> tuple[float, str]:
    t = s.t_s
    # on a tie the next event wins: its own sample is then left out of this window
    ends = [(next_t, "next_event")] if next_t is not None else []
    ends += [(ev.t_s + w.after_s, "after_s"), (float(t[-1]), "log_end")]
    if s.segment is not None:
        k = int(np.searchsorted(t, ev.t_s, side="left"))
        if k < t.size:
            rows = np.nonzero(s.segment == s.segment[k])[0]
            ends.append((float(t[rows[-1]]), "segment_end"))
    return min(ends, key=lambda it: it[0])


def event_metrics(s: Series, ev: Event, prev_t: float | None, next_t: float | None,
                  w: Windows = Windows()) -> EventMetrics:
    """The metrics of one event; prev_t / next_t: the neighbouring events' times (or None)."""
    t, e = s.t_s, s.err_m
    t1, why = _window_end(s, ev, next_t, w)
    if why == "next_event":   # the next event's own sample belongs to it, not to this one
        t1 = float(t[max(int(np.searchsorted(t, t1, side="left")) - 1, 0)])
    before0 = ev.t_s - w.before_s if prev_t is None else max(ev.t_s - w.before_s, prev_t)
    after = (t >= ev.t_s) & (t <= t1)
    before = (t >= before0) & (t < ev.t_s)
    notes = []
    rmse_before = rms(e[before])
    if not before.any():
        notes.append("no samples before the event: the band is band_min_m")
    band = max(w.band_min_m, w.band_rmse_factor * rmse_before) if math.isfinite(rmse_before) \
        else w.band_min_m
    peak = float(np.nanmax(e[after])) if np.isfinite(e[after]).any() else math.nan
    thrust_src = ("thrust_norm", s.thrust_norm)
    if s.thrust_norm is None or not np.isfinite(s.thrust_norm[after]).any():
        thrust_src = ("motor_out_mean", s.motor_out_mean)
    return EventMetrics(
        event=ev, window_s=(ev.t_s, t1), window_end=why, peak_m=peak,
        rmse_before_m=rmse_before, rmse_after_m=rms(e[after]), band_m=band,
        recovery_s=recovery_time(t, e, ev.t_s, t1, band, w.hold_s),
        thrust=chatter(t, thrust_src[1], thrust_src[0], after, w.cutoff_hz),
        motors=chatter(t, s.motor_out_mean, "motor_out_mean", after, w.cutoff_hz),
        gamma_hat_before=_means(t, s.gamma_hat, ev.t_s - w.gain_window_s, ev.t_s - 1e-9),
        gamma_hat_after=_means(t, s.gamma_hat, t1 - w.gain_window_s, t1),
        c_hat_before=_means(t, s.c_hat, ev.t_s - w.gain_window_s, ev.t_s - 1e-9),
        c_hat_after=_means(t, s.c_hat, t1 - w.gain_window_s, t1), notes=tuple(notes))


def all_events(s: Series, events: Sequence[Event], w: Windows = Windows()) -> list[EventMetrics]:
    """event_metrics of every event inside the log's time span, in time order."""
    evs = [ev for ev in sorted(events, key=lambda e: e.t_s)
           if s.t_s.size >= 2 and s.t_s[0] <= ev.t_s <= s.t_s[-1]]
    return [event_metrics(s, ev, evs[k - 1].t_s if k else None,
                          evs[k + 1].t_s if k + 1 < len(evs) else None, w)
            for k, ev in enumerate(evs)]


def series_from_log(data: dict[str, np.ndarray], controller: str | None) -> Series:
    """A flight log's columns (flight/log.py read_flight_log) as a Series: |e| from err_*_m (else
    ref − pos), Γ̂ / Ĉ only for controllers that adapt (not pid, not autopilot)."""
    t = np.asarray(data["t_mission_s"], dtype=float)
    if all(f"err_{a}_m" in data for a in AXES):
        err = np.stack([data[f"err_{a}_m"] for a in AXES], axis=1)
    else:
        err = np.stack([data[f"ref_{a}_m"] - data[f"pos_{a}_m"] for a in AXES], axis=1)

    def col(name: str) -> np.ndarray | None:
        return np.asarray(data[name], dtype=float) if name in data else None

    def gains(prefix: str) -> np.ndarray | None:
        if controller in NON_ADAPTIVE or not all(f"{prefix}_{a}" in data for a in AXES):
            return None
        return np.stack([data[f"{prefix}_{a}"] for a in AXES], axis=1)

    return Series(t_s=t, err_m=np.sqrt(np.sum(err**2, axis=1)), segment=col("segment"),
                  thrust_norm=col("thrust_norm"), motor_out_mean=col("motor_out_mean"),
                  gamma_hat=gains("gamma_hat"), c_hat=gains("c_hat"))


def flight_events(data: dict[str, np.ndarray], meta: dict,
                  w: Windows = Windows()) -> list[EventMetrics]:
    """The event metrics of a flight log (its columns and meta.json); [] without actions."""
    events = events_from_actions(meta.get("actions") or [])
    if not events or len(data.get("t_mission_s", ())) < 2:
        return []
    return all_events(series_from_log(data, meta.get("controller")), events, w)


def _f(v: float | None, fmt: str) -> str:
    return "-" if v is None or not math.isfinite(v) else format(v, fmt)


def table(rows: Sequence[EventMetrics]) -> str:
    """A plain-text table, one line per event (lengths m, times s; TV per s of the signal)."""
    head = (f"{'#':>2} {'t s':>6} {'action':<18} {'peak m':>7} {'RMSE<':>7} {'RMSE>':>7} "
            f"{'band m':>7} {'recov s':>8} {'TV/s':>7} {'HF>5Hz':>7} {'Ĉz<':>6} {'Ĉz>':>6}")
    lines = [head, "-" * len(head)]
    for m in rows:
        rec = "no" if m.recovery_s is None else f"{m.recovery_s:.2f}"
        lines.append(
            f"{m.event.index:>2} {m.event.t_s:6.1f} {m.event.what[:18]:<18} {_f(m.peak_m, '.3f'):>7} "
            f"{_f(m.rmse_before_m, '.3f'):>7} {_f(m.rmse_after_m, '.3f'):>7} "
            f"{m.band_m:7.3f} {rec:>8} "
            f"{_f(m.thrust.tv_per_s if m.thrust else None, '.3f'):>7} "
            f"{_f(m.thrust.hf_fraction if m.thrust else None, '.3f'):>7} "
            f"{_f(m.c_hat_before[2], '.2f'):>6} {_f(m.c_hat_after[2], '.2f'):>6}")
    srcs = sorted({m.thrust.signal for m in rows if m.thrust})
    lines.append("RMSE< / RMSE>: before / after the event; recov: until |e| stays in the band "
                 "for 1 s ('no': never)")
    lines.append(f"TV/s, HF>5Hz: of {', '.join(srcs) or 'no thrust signal'}; windows end: "
                 + ", ".join(f"#{m.event.index} {m.window_end}" for m in rows))
    return "\n".join(lines)
