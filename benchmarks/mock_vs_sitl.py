"""Differential closed-loop check: the rising circle on the realistic mock against real SITL.

    /tmp/heavy .venv/bin/python benchmarks/mock_vs_sitl.py [--seeds 0 1] [--speedup 2]
        [--autopilot px4 ardupilot] [--controller configs/controller.yaml ...] [--out DIR]

Flies ``asmc-offboard fly configs/missions/rising_circle.yaml`` at the attitude level on the
bundled mock (realistic by default: configs/realism.yaml; its own process, real sockets), once per
seed (``--mock-arg=--seed=S``), for each autopilot and controller config (``proposed``:
configs/controller.yaml with the proposed x/y gains, the defaults until 2026-12-15, written to
``OUT``), and prints per case the
mock's steady-state RMSE (the same `flight.log.steady_state_mask` as `fly`'s summary; up to the
breach when a flight ends in one), its outcome, and the ratio to the real-SITL number in `REAL`
(measured on this machine, PX4 v1.16.0 SIH and ArduPilot Copter 4.7-dev, see docs/results/real-autopilots.md). The
check passes when every ratio is within [1/1.5, 1.5]. One JSON line per flight goes to
``OUT/flights.jsonl``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from asmc_offboard.flight.log import position_rmse_m, read_flight_log, steady_state_mask

ROOT = Path(__file__).resolve().parents[1]
MISSION = ROOT / "configs" / "missions" / "rising_circle.yaml"
NEW, PAPER, PROPOSED = "configs/controller.yaml", "configs/controller_paper.yaml", "proposed"
PROPOSED_XY = {"k1": 2.0, "k2": 1.0, "c2": 2.0, "gamma": 0.5}  # the x/y gains before 2026-12-15
FACTOR = 1.5

# (autopilot, controller) -> (real RMSE [m], outcome, where it came from); real time, pymavlink
REAL = {
    ("px4", NEW): (0.094, "finished", "2026-12-15, 3 runs: 0.089, 0.097, 0.096 m (docs/results)"),
    ("px4", PROPOSED): (0.188, "tilt breach at t = 51.6 s (in the land segment)",
                        "2026-12-15 scripts/sitl_probe.py px4 --fly (docs/results: 0.15-0.22 m in 12 runs)"),
    ("px4", PAPER): (0.146, "tilt breach at t = 34.3 s, Ĉy at its cap 5",
                     "2026-12-15 scripts/sitl_probe.py px4 --fly --config controller_paper"),
    ("ardupilot", NEW): (0.0044, "finished",
                         "2026-12-15, 3 runs: 0.0044, 0.0045, 0.0043 m (sitl_probe.py --fly)"),
    ("ardupilot", PROPOSED): (0.0162, "finished", "2026-12-15 scripts/sitl_probe.py ardupilot --fly"),
    ("ardupilot", PAPER): (0.0164, "finished",
                           "2026-12-15 scripts/sitl_probe.py ardupilot --fly --config controller_paper"),
}


def proposed_config(out: Path) -> Path:
    """configs/controller.yaml with the proposed x/y gains, written into ``out``."""
    import yaml

    doc = yaml.safe_load((ROOT / NEW).read_text(encoding="utf-8"))
    for axis in ("x", "y"):
        doc["asmc"]["channels"][axis].update(PROPOSED_XY)
    path = out / "controller_proposed_xy.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return path


def fly_once(autopilot: str, controller: str, seed: int, speedup: float, log: Path) -> dict:
    argv = [sys.executable, "-P", "-m", "asmc_offboard.cli", "fly", str(MISSION), "--autopilot",
            autopilot, "--config", controller, "--speedup", f"{speedup:g}", "--log", str(log),
            "--quiet", f"--mock-arg=--seed={seed}"]
    proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=600,
                          check=False)
    data, meta = read_flight_log(log)
    rmse = position_rmse_m(data, steady_state_mask(data))
    c_hat = max(float(np.nanmax(data[f"c_hat_{a}"])) for a in "xyz")
    return {"autopilot": autopilot, "controller": controller, "seed": seed, "speedup": speedup,
            "exit_code": proc.returncode, "exit_reason": meta.get("exit_reason"),
            "exit_detail": meta.get("exit_detail", ""), "t_end_s": float(data["t_mission_s"][-1]),
            "ss_rmse_m": rmse, "c_hat_max": c_hat, "log": str(log)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--autopilot", nargs="+", default=["px4", "ardupilot"])
    ap.add_argument("--controller", nargs="+", default=[NEW, PROPOSED, PAPER],
                    help=f"controller config files, or '{PROPOSED}'")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--speedup", type=float, default=2.0)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "mock_vs_sitl")
    ap.add_argument("--real", type=str, default=None, metavar="JSON",
                    help='override real numbers: {"px4|configs/controller.yaml": 0.19, ...}')
    a = ap.parse_args(argv)
    real = {k: v[0] for k, v in REAL.items()}
    if a.real:
        for key, val in json.loads(a.real).items():
            who, cfg = key.split("|")
            real[(who, cfg)] = float(val)
    a.out.mkdir(parents=True, exist_ok=True)
    ok = True
    with (a.out / "flights.jsonl").open("a", encoding="utf-8") as jl:
        for who in a.autopilot:
            for cfg in a.controller:
                runs = []
                path = str(proposed_config(a.out)) if cfg == PROPOSED else cfg
                for seed in a.seeds:
                    log = a.out / f"{who}-{Path(cfg).stem}-seed{seed}"
                    res = fly_once(who, path, seed, a.speedup, log)
                    res["controller"] = cfg
                    jl.write(json.dumps(res) + "\n")
                    runs.append(res)
                rm = [r["ss_rmse_m"] for r in runs]
                ref = real.get((who, cfg))
                ratio = float(np.mean(rm)) / ref if ref else float("nan")
                good = ref is not None and 1 / FACTOR <= ratio <= FACTOR
                ok &= good
                outcomes = ", ".join(f"{r['exit_reason']} at {r['t_end_s']:.1f} s" for r in runs)
                print(f"{who:9s} {Path(cfg).stem:17s} mock {', '.join(f'{v:.4f}' for v in rm)} m"
                      f" ({outcomes}; Ĉ max {max(r['c_hat_max'] for r in runs):.2f})"
                      f"  real {ref if ref else 'n/a'}  ratio {ratio:.2f}"
                      f"  {'ok' if good else 'OUTSIDE 1.5x'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
