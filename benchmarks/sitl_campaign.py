"""Fly a set of missions against REAL PX4 / ArduPilot SITL, one flight at a time, and tabulate them.

Each flight starts its own autopilot (tests/sitl_autopilots.py), flies the CLI
(`asmc-offboard fly ... --connect URL`), stops the autopilot, and reads the flight log back with
the same metrics as `asmc-offboard report` (docs/control-law.md, docs/results/real-autopilots.md):

    .venv/bin/python benchmarks/sitl_campaign.py --autopilot px4 ardupilot --level attitude rates \
        --controller asmc --runs 3 --out out/sitl
    .venv/bin/python benchmarks/sitl_campaign.py --autopilot px4 --controller benchmark pid

Prints one markdown row per flight and a JSON line per flight to OUT/flights.jsonl. Run it on an
otherwise idle machine: the autopilots run at real time and take the 2 cores seriously.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from sitl_autopilots import AUTOPILOTS, fly_argv

from asmc_offboard.flight.log import read_flight_log


def fly_once(ap_name: str, mission: Path, level: str, controller: str, backend: str,
             log_dir: Path, extra: list[str]) -> dict:
    cls = AUTOPILOTS[ap_name]
    argv = fly_argv(cls, mission, log_dir, level, backend, controller, extra)
    t0 = time.monotonic()
    with cls(log_path=log_dir.parent / f"{log_dir.name}.sitl.log"):
        proc = subprocess.run(argv, check=False, cwd=ROOT, capture_output=True, text=True, timeout=1200,
                              stdin=subprocess.DEVNULL)
    rep = subprocess.run([sys.executable, "-P", "-m", "asmc_offboard.cli", "report", str(log_dir),
                          "--json", "--no-plots"], check=False, cwd=ROOT, capture_output=True, text=True)
    doc = json.loads(rep.stdout.strip().splitlines()[-1]) if rep.returncode == 0 else {}
    data, meta = read_flight_log(log_dir)
    ctrl = next(iter(doc.get("controllers", {}).values()), {})
    thrust = ctrl.get("controls", {}).get("u1_thrust_n", {})
    dt = data["dt_s"]
    return {
        "autopilot": ap_name, "level": level, "controller": controller, "backend": backend,
        "mission": mission.stem, "exit_code": proc.returncode,
        "exit_reason": meta.get("exit_reason"), "exit_detail": meta.get("exit_detail", ""),
        "handback": meta.get("handback_mode"), "handback_ok": meta.get("handback_ok"),
        "ss_rmse_m": doc.get("trajectory_steady_state_rmse_m"),
        "thrust_tv_n": thrust.get("tv"), "thrust_hf_fraction": thrust.get("hf_power_fraction"),
        "c_hat_end": [float(data[f"c_hat_{a}"][-1]) for a in "xyz"] if len(dt) else None,
        "c_hat_max": [float(np.max(data[f"c_hat_{a}"])) for a in "xyz"] if len(dt) else None,
        "rate_hz": float(1.0 / np.mean(dt)) if len(dt) else None,
        "dt_p50_ms": float(np.median(dt) * 1e3) if len(dt) else None,
        "dt_p5_p95_ms": [float(np.percentile(dt, q) * 1e3) for q in (5, 95)] if len(dt) else None,
        "wall_s": time.monotonic() - t0, "log": str(log_dir),
    }


def row(r: dict) -> str:
    ok = "finished, LAND confirmed" if r["exit_code"] == 0 and r["handback_ok"] else (
        f"{r['exit_reason']} ({r['exit_detail'][:60]})")
    rmse = f"{r['ss_rmse_m']:.3f}" if r["ss_rmse_m"] is not None else "-"
    tv = f"{r['thrust_tv_n']:.0f}" if r["thrust_tv_n"] is not None else "-"
    hf = f"{r['thrust_hf_fraction']:.3f}" if r["thrust_hf_fraction"] is not None else "-"
    return (f"| {r['autopilot']} | {r['mission']} | {r['level']} | {r['controller']} | "
            f"{r['backend']} | {ok} | {rmse} | {tv} | {hf} | {r['rate_hz']:.1f} |")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--autopilot", nargs="+", default=["px4", "ardupilot"], choices=AUTOPILOTS)
    p.add_argument("--mission", nargs="+", default=["rising_circle"])
    p.add_argument("--level", nargs="+", default=["attitude"], choices=["attitude", "rates"])
    p.add_argument("--controller", nargs="+", default=["asmc"],
                   choices=["asmc", "benchmark", "pid"])
    p.add_argument("--backend", nargs="+", default=["pymavlink"], choices=["pymavlink", "mavsdk"])
    p.add_argument("--runs", type=int, default=1)
    p.add_argument("--out", type=Path, default=Path("out/sitl"))
    p.add_argument("--fly-arg", action="append", default=[], help="extra `fly` argument")
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    print("| autopilot | mission | level | controller | backend | outcome | ss RMSE [m] | "
          "thrust TV [N] | thrust power > 5 Hz | loop [Hz] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    n = 0
    with open(args.out / "flights.jsonl", "a") as jl:
        for ap in args.autopilot:
            if AUTOPILOTS[ap].missing():
                print(f"skip {ap}: {AUTOPILOTS[ap].missing()}", file=sys.stderr)
                continue
            for mission in args.mission:
                path = Path(mission)
                if not path.suffix:
                    path = ROOT / "configs" / "missions" / f"{mission}.yaml"
                for level in args.level:
                    for ctrl in args.controller:
                        for backend in args.backend:
                            for k in range(args.runs):
                                n += 1
                                stamp = time.strftime("%H%M%S")
                                log = args.out / f"{ap}-{path.stem}-{level}-{ctrl}-{backend}-{stamp}-{k}"
                                r = fly_once(ap, path, level, ctrl, backend, log, args.fly_arg)
                                jl.write(json.dumps(r) + "\n")
                                jl.flush()
                                print(row(r), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
