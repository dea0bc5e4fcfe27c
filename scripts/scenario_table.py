"""Print the scenario table of docs/results/scenarios.md: `asmc-offboard simulate` for A, B, C with the three controllers.

    .venv/bin/python scripts/scenario_table.py [--config configs/controller.yaml] [--out DIR]

Each scenario runs through the real command line into DIR/<scenario>/metrics.json, and one
markdown row per (scenario, controller) is printed from those files.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CONTROLLERS = ("asmc", "benchmark", "pid")


def _g(x: float) -> str:
    return f"{x:.3g}"


def _roll_torque(ctl: dict) -> dict:
    """The roll torque's metrics: 'u2_roll_n_m', or 'u2_roll_nm' in metrics written before."""
    return ctl["u2_roll_n_m"] if "u2_roll_n_m" in ctl else ctl["u2_roll_nm"]


def row(scenario: str, name: str, m: dict) -> str:
    ax, ctl = m["axes"], m["controls"]
    over = [ax[a]["overshoot_pct"] for a in "xyz"]
    settle = [ax[a]["settling_time_s"] for a in "xyz"]
    over_s = "–" if all(v is None for v in over) else "/".join(f"{v:.1f}" for v in over)
    settle_s = "–" if all(v is None for v in settle) else "/".join(
        "–" if v is None else f"{v:.2f}" for v in settle)
    return (f"| {scenario} | {name} | {m['ss_rmse_3d_m']:.4f} | {m['rmse_3d_m']:.3f} | "
            f"{ax['z']['max_abs_m']:.3f} | {_g(ctl['u1_thrust_n']['tv'])} | "
            f"{_g(_roll_torque(ctl)['tv'])} | {ctl['u1_thrust_n']['hf_power_fraction']:.2e} | "
            f"{over_s} | {settle_s} |")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default=None, help="controller config (default: the package's)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: a temp dir)")
    args = p.parse_args(argv)
    out = args.out or Path(tempfile.mkdtemp(prefix="scenarios-"))
    for sc in ("A", "B", "C"):
        cmd = [sys.executable, "-P", "-m", "asmc_offboard", "simulate", "--scenario", sc,
               "--controller", *CONTROLLERS, "--out", str(out / sc), "--no-plots"]
        if args.config:
            cmd += ["--config", args.config]
        subprocess.run(cmd, check=True, capture_output=True)
        metrics = json.loads((out / sc / "metrics.json").read_text())["controllers"]
        for name in CONTROLLERS:
            print(row(sc, name, metrics[name]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
