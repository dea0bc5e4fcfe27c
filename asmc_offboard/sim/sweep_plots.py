"""Figures of a robustness sweep: per-controller histograms and CDFs side by side."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

METRICS = (("ss_rmse_m", "steady-state RMSE [m]"), ("max_err_ss_m", "steady-state max |e| [m]"),
           ("thrust_tv_n", "thrust TV Σ|Δu1| [N]"))


def plot_sweep(per_flight: dict[str, dict[str, np.ndarray]], out_dir: str | Path,
               title: str = "") -> list[Path]:
    """per_flight: controller → {metric → (N,) values, 'failed' → (N,) codes}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, axs = plt.subplots(1, len(METRICS), figsize=(14, 4))
    for ax, (key, label) in zip(axs, METRICS):
        for name, f in per_flight.items():
            v = np.sort(f[key][f["failed"] == 0])
            if v.size:
                ax.plot(v, np.arange(1, v.size + 1) / v.size, label=name)
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of flights")
        ax.grid(True, which="both", alpha=0.3)
    axs[0].legend()
    fig.suptitle(f"{title} CDFs")
    fig.tight_layout()
    fig.savefig(out / "sweep_cdf.png", dpi=110)
    plt.close(fig)
    paths.append(out / "sweep_cdf.png")

    fig, axs = plt.subplots(1, len(METRICS), figsize=(14, 4))
    for ax, (key, label) in zip(axs, METRICS):
        vals = {n: f[key][f["failed"] == 0] for n, f in per_flight.items()}
        pos = np.concatenate([v[v > 0] for v in vals.values()] or [np.array([1.0])])
        if pos.size:
            bins = np.logspace(np.log10(pos.min()), np.log10(pos.max()) + 1e-9, 40)
            for name, v in vals.items():
                ax.hist(v[v > 0], bins=bins, alpha=0.5, label=name)
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("flights")
    axs[0].legend()
    fig.suptitle(f"{title} histograms")
    fig.tight_layout()
    fig.savefig(out / "sweep_hist.png", dpi=110)
    plt.close(fig)
    paths.append(out / "sweep_hist.png")
    return paths
