"""The paper's figures as PNGs: 3-D path, position and attitude vs reference, errors, controls,
adaptive gains vs the benchmark's constants. Input: flights with the `SimResult` attributes
(t_s, state, ref, u, att_d, c_hat, c1), keyed by a label. Writes files; computes nothing new.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

CHANNEL_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def gain_channels(flights: dict) -> list[int]:
    """The channels (0-5: x y z roll pitch yaw) whose switching gain has data to draw.

    An attitude-level flight has no inner loop of its own: its roll / pitch / yaw gains are all
    zero and get no (empty) panel. A benchmark flight has its constant C1 on every channel."""
    if "benchmark" in flights:
        return list(range(6))
    return [j for j in range(6) if any(np.any(f.c_hat[:, j]) for f in flights.values())]


def plot_all(flights: dict, out_dir: str | Path, title: str = "") -> list[Path]:
    """Write every figure for the given flights; returns the file paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    first = next(iter(flights.values()))
    paths = []

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*first.ref[:, 0:3].T, "k--", lw=1, label="reference")
    for name, f in flights.items():
        ax.plot(*f.state[:, 0:3].T, lw=1.2, label=name)
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_zlabel("z up [m]")
    ax.set_title(f"{title} 3-D path")
    ax.legend()
    paths.append(_save(fig, out / "path_3d.png"))

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, lab in enumerate(("x [m]", "y [m]", "z [m]")):
        axs[j].plot(first.t_s, first.ref[:, j], "k--", lw=1, label="reference")
        for name, f in flights.items():
            axs[j].plot(f.t_s, f.state[:, j], lw=1, label=name)
        axs[j].set_ylabel(lab)
    axs[0].legend(loc="best")
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} position vs reference")
    paths.append(_save(fig, out / "position.png"))

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, lab in enumerate(("roll φ [rad]", "pitch θ [rad]", "yaw ψ [rad]")):
        for name, f in flights.items():
            axs[j].plot(f.t_s, f.state[:, 6 + j], lw=1, label=f"{name}")
            axs[j].plot(f.t_s, f.att_d[:, j], lw=0.8, ls=":", label=f"{name} desired")
        axs[j].set_ylabel(lab)
    axs[0].legend(loc="best", fontsize=7)
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} attitude vs desired")
    paths.append(_save(fig, out / "attitude.png"))

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, lab in enumerate(("e_x [m]", "e_y [m]", "e_z [m]")):
        for name, f in flights.items():
            axs[j].plot(f.t_s, f.state[:, j] - f.ref[:, j], lw=1, label=name)
        axs[j].set_ylabel(lab)
        axs[j].axhline(0.0, color="k", lw=0.5)
    axs[0].legend(loc="best")
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} tracking errors")
    paths.append(_save(fig, out / "errors.png"))

    fig, axs = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for j, lab in enumerate(("u1 thrust [N]", "u2 roll [N m]", "u3 pitch [N m]", "u4 yaw [N m]")):
        for name, f in flights.items():
            axs[j].plot(f.t_s, f.u[:, j], lw=0.7, label=name)
        axs[j].set_ylabel(lab)
    axs[0].legend(loc="best")
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} control signals")
    paths.append(_save(fig, out / "controls.png"))

    channels = gain_channels(flights)
    if channels:  # no gain data at all (e.g. a PID flight): no figure rather than an empty one
        paths.append(_gains_figure(flights, channels, out))
    return paths


def _gains_figure(flights: dict, channels: list[int], out: Path) -> Path:
    first = next(iter(flights.values()))
    adaptive = {n: f for n, f in flights.items() if n != "benchmark"}
    ncols = min(3, max(1, len(channels)))
    nrows = max(1, math.ceil(len(channels) / 3))
    fig, axs = plt.subplots(nrows, ncols, figsize=(11, 3 * nrows + 0.5), sharex=True,
                            squeeze=False)
    for k, j in enumerate(channels):
        a = axs[k // ncols, k % ncols]
        for name, f in adaptive.items():
            if np.any(f.c_hat[:, j]):
                a.plot(f.t_s, f.c_hat[:, j], lw=1, label=f"{name} Ĉ")
        a.axhline(float(first.c1[j]), color="r", ls="--", lw=1, label="benchmark C1")
        a.set_title(f"switching gain, {CHANNEL_NAMES[j]}")
        a.set_xlabel("t [s]")
    for k in range(len(channels), nrows * ncols):
        axs[k // ncols, k % ncols].set_visible(False)
    axs[0, 0].legend(loc="best", fontsize=7)
    return _save(fig, out / "gains.png")


def plot_mission_preview(mission, path: Path) -> Path:
    """`asmc-offboard check`'s figure: the mission's 3-D path and its position, velocity and
    acceleration against time, segment starts marked."""
    d = mission.sample(0.02)
    t, p = d["t_s"], d["pos_enu_m"]
    fig = plt.figure(figsize=(12, 6))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*p.T, lw=1.2)
    for seg in mission.segments:
        ax.scatter(*seg.start_enu_m, s=12)
        ax.text(*seg.start_enu_m, f"{seg.index}:{seg.kind.value}", fontsize=7)
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_zlabel("z up [m]")
    ax.set_title(f"mission '{mission.name}' ({mission.duration_s:.1f} s)")
    series = ((p, "position [m]"), (d["vel_enu_m_s"], "velocity [m/s]"),
              (d["acc_enu_m_s2"], "acceleration [m/s²]"))
    for k, (y, label) in enumerate(series):
        a = fig.add_subplot(3, 2, 2 * k + 2)
        for j, axis in enumerate("xyz"):
            a.plot(t, y[:, j], lw=1, label=axis)
        for seg in mission.segments:
            a.axvline(seg.t0_s, color="0.8", lw=0.6)
        a.set_ylabel(label)
        if k == 0:
            a.legend(loc="best", fontsize=7)
    a.set_xlabel("mission time [s]")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
