"""`asmc-offboard sweep`: thousands of randomised flights per controller, as distributions."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from asmc_offboard.cli.extras import draw
from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_SCENARIOS,
    DEFAULT_SWEEP,
    DEFAULT_VEHICLE,
)
from asmc_offboard.sim import sweep as S
from asmc_offboard.sim.scenarios import SCENARIO_NAMES, load_scenario
from asmc_offboard.sim.simulate import ControllerKind

CHUNK = 100   # flights per kernel call: granularity of the progress bar


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="randomised robustness sweep (distributions per controller)",
                       description="Fly N randomised flights (mass, inertia, disturbances, initial "
                                   "offsets, sensor noise, control jitter) per controller.")
    p.add_argument("--scenario", choices=SCENARIO_NAMES, default="C")
    p.add_argument("--n", type=int, default=1000, help="flights per controller (default 1000)")
    p.add_argument("--controller", nargs="+", default=["asmc", "benchmark", "pid"],
                   choices=[k.value for k in ControllerKind])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("out/sweep"))
    p.add_argument("--ranges", type=Path, default=None, help="ranges file (default: the bundled sweep.yaml)")
    p.add_argument("--config", type=Path, default=None, help="controller config (default: the bundled controller.yaml)")
    p.add_argument("--vehicle", type=Path, default=None,
                   help="vehicle config (default: the bundled vehicle_os4.yaml)")
    p.add_argument("--duration", type=float, default=None, help="override the scenario duration [s]")
    p.add_argument("--json", action="store_true", help="print sweep.json on stdout")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=run)


def fly_chunked(kind: str, flights: S.FlightSet, ctrl, vehicle, scen, duration, bar) -> np.ndarray:
    parts = []
    for start in range(0, flights.n, CHUNK):
        sub = flights.subset(slice(start, min(start + CHUNK, flights.n)))
        summary, _ = S.fly_batch(kind, sub, ctrl, vehicle, scen, duration_s=duration)
        parts.append(summary)
        bar.update(sub.n)
    return np.concatenate(parts)


def run(args: argparse.Namespace) -> int:
    if args.n < 1:
        print("asmc-offboard sweep: --n must be ≥ 1", file=sys.stderr)
        return 2
    from tqdm import tqdm  # only here: a progress bar is no part of flying

    # the defaults are resolved here, at the command line, and nowhere below it
    vehicle = load_vehicle(args.vehicle or DEFAULT_VEHICLE)
    ctrl = load_controller(args.config or DEFAULT_CONTROLLER)
    scen = load_scenario(args.scenario, DEFAULT_SCENARIOS, nominal_mass_kg=vehicle.mass_kg)
    ranges = S.load_sweep_config(args.ranges or DEFAULT_SWEEP)
    flights = S.sample_flights(ranges, scen, vehicle, args.n, args.seed)
    stats, per_flight, wall = {}, {}, {}
    with tqdm(total=args.n * len(args.controller), desc="sweep", unit="flight", delay=1.0,
              file=sys.stderr, disable=None) as bar:
        for name in args.controller:
            t0 = time.perf_counter()
            summary = fly_chunked(name, flights, ctrl, vehicle, scen, args.duration, bar)
            wall[name] = time.perf_counter() - t0
            stats[name] = S.statistics(summary)
            per_flight[name] = S.per_flight(summary)
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"scenario": scen.name, "n": args.n, "seed": args.seed,
           "duration_s": args.duration or scen.duration_s,
           "steady_state_from_s": scen.steady_state_from_s, "ranges": asdict(ranges),
           "controller_config": ctrl.source, "wall_s": wall,
           "controllers": {n: s.to_dict() for n, s in stats.items()}}
    (args.out / "sweep.json").write_text(json.dumps(doc, indent=2))
    np.savez_compressed(args.out / "per_flight.npz",
                        **{f"{c}_{k}": v for c, f in per_flight.items() for k, v in f.items()})
    figs = draw(args.no_plots, "asmc_offboard.sim.sweep_plots", "plot_sweep", per_flight, args.out,
                f"Sweep, scenario {scen.name}:")
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"Sweep of scenario {scen.name}: {args.n} flights per controller, seed {args.seed}, "
              f"ranges {ranges.source}")
        print(S.table(stats))
        print("wall time: " + ", ".join(f"{n} {w:.1f} s" for n, w in wall.items()))
        print(f"wrote {args.out / 'sweep.json'}" + (f" and {len(figs)} figures" if figs else ""))
    return 0
