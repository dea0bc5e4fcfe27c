"""Figures of the disturbance metrics (sim/disturbance_metrics.py): one flight around each of its
events (``disturbances.png``), and several flights of one mission overlaid (``compare``).
Writes files; computes nothing new."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from asmc_offboard.sim.disturbance_metrics import EventMetrics, Series, Windows

MAX_EVENTS = 6   # columns of a figure; a mission with more gets its first six drawn


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _span(s: Series, m: EventMetrics, w: Windows) -> np.ndarray:
    return (s.t_s >= m.event.t_s - w.before_s) & (s.t_s <= m.window_s[1])


def _has(y: np.ndarray | None, mask: np.ndarray) -> bool:
    return y is not None and bool(np.isfinite(y[mask]).any())


def plot_disturbances(s: Series, events: Sequence[EventMetrics], path: Path, title: str = "",
                      w: Windows = Windows()) -> Path:
    """One column per event: |e| with its recovery band, Γ̂z and the thrust below it (a row
    only where some event has data for it), time since the event on x."""
    events = list(events)[:MAX_EVENTS]
    if not events:
        raise ValueError("plot_disturbances: no events to draw")
    masks = [_span(s, m, w) for m in events]
    thrust = s.thrust_norm if any(_has(s.thrust_norm, k) for k in masks) else s.motor_out_mean
    thrust_name = "thrust_norm" if thrust is s.thrust_norm else "motor_out_mean"
    rows = [("err", "|e| position error [m]")]
    if any(_has(s.gamma_hat[:, 2] if s.gamma_hat is not None else None, k) for k in masks):
        rows.append(("gamma", "Γ̂z [m/s²]"))
    if any(_has(thrust, k) for k in masks):
        rows.append(("thrust", f"{thrust_name} [0..1]"))
    fig, axes = plt.subplots(len(rows), len(events), figsize=(4.2 * len(events), 2.4 * len(rows)),
                             sharex="col", squeeze=False)
    for j, (m, mask) in enumerate(zip(events, masks, strict=True)):
        tt = s.t_s[mask] - m.event.t_s
        for i, (kind, ylabel) in enumerate(rows):
            ax = axes[i, j]
            if kind == "err":
                ax.plot(tt, s.err_m[mask], lw=1.0)
                ax.axhline(m.band_m, color="0.5", ls="--", lw=0.8, label=f"band {m.band_m:.3f} m")
                if m.recovery_s is not None:
                    ax.axvline(m.recovery_s, color="tab:green", lw=0.8,
                               label=f"recovered {m.recovery_s:.2f} s")
                ax.set_title(f"#{m.event.index} {m.event.what}", fontsize=9)
                ax.legend(fontsize=7, loc="upper right")
            elif kind == "gamma":
                ax.plot(tt, s.gamma_hat[mask, 2], lw=1.0, color="tab:purple")
            else:
                ax.plot(tt, thrust[mask], lw=0.8, color="tab:red")
            ax.axvline(0.0, color="k", lw=0.6)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(ylabel)
        axes[-1, j].set_xlabel("time since the event [s]")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


# one colour per controller in every figure (a campaign whose benchmark never finished drew
# the autopilot in the benchmark's colour); other names take the next colours in order
CONTROLLER_ORDER = ("asmc", "pid", "benchmark", "autopilot")


def _colour(label: str, order: list[str]) -> str:
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    name = label.split()[0]
    if not order:
        order.extend(CONTROLLER_ORDER)
    if name not in order:
        order.append(name)
    return colours[order.index(name) % len(colours)]


def _legend_label(label: str, seen: set[str]) -> str:
    """The controller's name on its first line in a panel, nothing on its other runs' lines."""
    name = label.split()[0]
    if name in seen:
        return "_nolegend_"
    seen.add(name)
    return name


def plot_compare(flights: dict[str, tuple[Series, Sequence[EventMetrics]]], path: Path,
                 title: str = "", w: Windows = Windows()) -> Path:
    """Several flights of one mission: |e| around each event (the k-th event of each flight,
    time since it on x), one line per flight, coloured by the controller (the label's first
    word). Flights without events: |e| over the whole mission time."""
    if not flights:
        raise ValueError("plot_compare: no flights to draw")
    n_events = min(max((len(ev) for _, ev in flights.values()), default=0), MAX_EVENTS)
    order: list[str] = []
    if n_events == 0:
        fig, ax = plt.subplots(figsize=(9, 3.6))
        seen: set[str] = set()
        for label, (s, _) in flights.items():
            ax.plot(s.t_s, s.err_m, lw=1.0, label=_legend_label(label, seen),
                    color=_colour(label, order))
        ax.set_xlabel("mission time [s]")
        ax.set_ylabel("|e| position error [m]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("no mission actions: the error over the whole flight", fontsize=9)
    else:
        fig, axes = plt.subplots(1, n_events, figsize=(4.6 * n_events, 3.6), squeeze=False)
        for k in range(n_events):
            ax = axes[0, k]
            names = []
            seen = set[str]()
            for label, (s, events) in flights.items():
                if k >= len(events):
                    continue
                m = events[k]
                mask = _span(s, m, w)
                ax.plot(s.t_s[mask] - m.event.t_s, s.err_m[mask], lw=1.0,
                        label=_legend_label(label, seen), color=_colour(label, order))
                names.append(f"#{m.event.index} {m.event.what}")
            ax.axvline(0.0, color="k", lw=0.6)
            ax.set_title(f"event {names[0] if names else '?'}", fontsize=9)
            ax.set_xlabel("time since the event [s]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
        axes[0, 0].set_ylabel("|e| position error [m]")
    if title:
        fig.suptitle(title)
    return _save(fig, path)
