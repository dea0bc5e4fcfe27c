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
from mpl_toolkits.mplot3d import proj3d

CHANNEL_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
# Ĉ has the unit of its channel's virtual control U (docs/model.md): an acceleration for x, y, z,
# an angular acceleration for roll, pitch, yaw
GAIN_UNITS = ("m/s²", "m/s²", "m/s²", "rad/s²", "rad/s²", "rad/s²")
CONTROL_LABELS = ("u1 thrust [N]", "u2 roll [N m]", "u3 pitch [N m]", "u4 yaw [N m]")
# a constant-gain sign(s) law chatters: drawn first, thinner and lighter, so that the adaptive
# controller's trace on top stays visible
CHATTERING = frozenset({"benchmark"})


def _styled(flights: dict) -> list[tuple[str, object, dict]]:
    """(name, flight, plot style) in draw order: chattering controllers first and faded; each
    name keeps the colour of its place in `flights`."""
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    items = [(name, f, {"color": colours[k % len(colours)], "zorder": 2, "lw": 1.0})
             for k, (name, f) in enumerate(flights.items())]
    for name, _, style in items:
        if name in CHATTERING and len(items) > 1:
            style.update(zorder=1, lw=0.5, alpha=0.55)
    return sorted(items, key=lambda it: it[2]["zorder"])


def control_channels(flights: dict) -> list[int]:
    """The controls (0 u1 thrust, 1-3 u2-u4 torques) with data to draw: a torque that is zero
    throughout every flight (an attitude-level flight, where the autopilot runs the inner loop;
    a yaw that is never asked to move) gets no (empty) panel."""
    return [0] + [j for j in (1, 2, 3)
                  if any(np.any(np.nan_to_num(f.u[:, j])) for f in flights.values())]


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
        axs[j].plot(first.t_s, first.ref[:, j], "k--", lw=1, label="reference", zorder=3)
        for name, f, style in _styled(flights):
            axs[j].plot(f.t_s, f.state[:, j], label=name, **style)
        axs[j].set_ylabel(lab)
    axs[0].legend(loc="best")
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} position vs reference")
    paths.append(_save(fig, out / "position.png"))

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, lab in enumerate(("roll φ [rad]", "pitch θ [rad]", "yaw ψ [rad]")):
        for name, f, style in _styled(flights):
            axs[j].plot(f.t_s, f.state[:, 6 + j], label=f"{name}", **style)
            axs[j].plot(f.t_s, f.att_d[:, j], ls=":", label=f"{name} desired",
                        **{**style, "lw": 0.8 * style["lw"]})
        axs[j].set_ylabel(lab)
    axs[0].legend(loc="best", fontsize=7)
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} attitude vs desired")
    paths.append(_save(fig, out / "attitude.png"))

    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for j, lab in enumerate(("e_x [m]", "e_y [m]", "e_z [m]")):
        for name, f, style in _styled(flights):
            axs[j].plot(f.t_s, f.state[:, j] - f.ref[:, j], label=name, **style)
        axs[j].set_ylabel(lab)
        axs[j].axhline(0.0, color="k", lw=0.5)
    axs[0].legend(loc="best")
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(f"{title} tracking errors")
    paths.append(_save(fig, out / "errors.png"))

    paths.append(_controls_figure(flights, title, out))

    channels = gain_channels(flights)
    if channels:  # no gain data at all (e.g. a PID flight): no figure rather than an empty one
        paths.append(_gains_figure(flights, channels, out))
    return paths


def _controls_figure(flights: dict, title: str, out: Path) -> Path:
    """u1 and the torques that carry data; one column per controller, each panel on its own
    scale, so that one controller's chatter can neither hide nor flatten another's trace."""
    rows = control_channels(flights)
    styled = sorted(_styled(flights), key=lambda it: list(flights).index(it[0]))
    ncols = len(styled)
    fig, axs = plt.subplots(len(rows), ncols, figsize=(4.5 * ncols + 3.5, 2.2 * len(rows) + 1.2),
                            sharex=True, squeeze=False)
    for c, (name, f, style) in enumerate(styled):
        for r, j in enumerate(rows):
            axs[r, c].plot(f.t_s, f.u[:, j], color=style["color"], lw=0.7)
            if c == 0:
                axs[r, c].set_ylabel(CONTROL_LABELS[j])
        axs[0, c].set_title(name)
        axs[-1, c].set_xlabel("t [s]")
    dropped = [CONTROL_LABELS[j].split(" [")[0] for j in (1, 2, 3) if j not in rows]
    note = (f"\n({', '.join(dropped)}: zero throughout, not drawn"
            + ("; the autopilot ran the attitude loop" if len(dropped) == 3 else "") + ")"
            if dropped else "")
    fig.suptitle(f"{title} control signals{note}")
    return _save(fig, out / "controls.png")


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
        if "benchmark" in flights:  # its constant gain, only beside a benchmark flight
            a.axhline(float(first.c1[j]), color="r", ls="--", lw=1, label="benchmark C1")
        a.set_title(f"switching gain, {CHANNEL_NAMES[j]}")
        a.set_ylabel(f"Ĉ {CHANNEL_NAMES[j]} [{GAIN_UNITS[j]}]")
        a.set_xlabel("t [s]")
    for k in range(len(channels), nrows * ncols):
        axs[k // ncols, k % ncols].set_visible(False)
    axs[0, 0].legend(loc="best", fontsize=7)
    return _save(fig, out / "gains.png")


LABEL_NEAR_PX = 40.0  # segment starts closer than this on the screen share one label


def label_groups(points_px: np.ndarray, names: list[str],
                 near_px: float) -> list[tuple[int, list[str]]]:
    """(index of the first point, names) per group of points closer than near_px to a group's
    first point: one stacked label per place on the screen, none on top of another."""
    groups: list[tuple[int, list[str]]] = []
    for k, name in enumerate(names):
        for first, group in groups:
            if np.linalg.norm(points_px[k] - points_px[first]) < near_px:
                group.append(name)
                break
        else:
            groups.append((k, [name]))
    return groups


def plot_mission_preview(mission, path: Path) -> Path:
    """`asmc-offboard check`'s figure: the mission's 3-D path and its position, velocity and
    acceleration against time, segment starts marked."""
    d = mission.sample(0.02)
    t, p = d["t_s"], d["pos_enu_m"]
    fig = plt.figure(figsize=(12, 6.4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*p.T, lw=1.2)
    fig.canvas.draw()  # the 3-D view's limits, so that starts can be placed on the screen
    starts = np.array([seg.start_enu_m for seg in mission.segments], dtype=float)
    x2, y2, _ = proj3d.proj_transform(*starts.T, ax.get_proj())
    pixels = ax.transData.transform(np.column_stack([x2, y2]))
    names = [f"{seg.index}:{seg.kind.value}" for seg in mission.segments]
    for k, group in label_groups(pixels, names, LABEL_NEAR_PX):
        ax.scatter(*starts[k], s=12)
        ax.text(*starts[k], "\n".join(group), fontsize=7, va="bottom")
    ax.set_xlabel("x east [m]")
    ax.set_ylabel("y north [m]")
    ax.set_zlabel("z up [m]")
    # the figure's title, not the 3-D axes' (whose title the projection box clips)
    fig.suptitle(f"mission '{mission.name}' ({mission.duration_s:.1f} s, "
                 f"{len(mission.segments)} segments)")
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
            top = a.secondary_xaxis("top")  # which segment starts at each grey line
            top.set_xticks([seg.t0_s for seg in mission.segments],
                           [str(seg.index) for seg in mission.segments], fontsize=6)
            top.set_xlabel("segment", fontsize=7)
    a.set_xlabel("mission time [s]")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
