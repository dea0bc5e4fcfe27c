"""Sweep throughput: vehicle-steps per second for batches of N = 1, 100, 1000 flights of
scenario C (40 s at 1 kHz, randomised as configs/sweep.yaml), against the single-vehicle path
(one N = 1 kernel call per flight, in a Python loop) measured in the same run.

Usage: python benchmarks/bench_sweep.py [--controller asmc] [--single-flights 20] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numba

from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_SCENARIOS,
    DEFAULT_SWEEP,
    DEFAULT_VEHICLE,
)
from asmc_offboard.sim import sweep as S
from asmc_offboard.sim.scenarios import load_scenario


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", default="asmc", choices=["asmc", "benchmark", "pid"])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 100, 1000])
    ap.add_argument("--single-flights", type=int, default=20,
                    help="flights flown one by one for the single-path baseline (default 20)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    # the bundled configs, named explicitly
    vehicle, ctrl = load_vehicle(DEFAULT_VEHICLE), load_controller(DEFAULT_CONTROLLER)
    scen = load_scenario("C", DEFAULT_SCENARIOS, nominal_mass_kg=vehicle.mass_kg)
    ranges = S.load_sweep_config(DEFAULT_SWEEP)
    steps = int(round(scen.duration_s / scen.dt_s))
    flights = S.sample_flights(ranges, scen, vehicle, max(args.sizes + [args.single_flights]), args.seed)
    S.fly_batch(args.controller, flights.subset([0]), ctrl, vehicle, scen, duration_s=0.01)  # compile

    t0 = time.perf_counter()
    for i in range(args.single_flights):
        S.fly_batch(args.controller, flights.subset([i]), ctrl, vehicle, scen)
    single_wall = time.perf_counter() - t0
    single_rate = args.single_flights * steps / single_wall
    rows = [{"what": f"single path, {args.single_flights} flights one by one",
             "flights": args.single_flights, "wall_s": single_wall,
             "vehicle_steps_per_s": single_rate, "ratio_vs_single": 1.0}]
    for n in args.sizes:
        t0 = time.perf_counter()
        S.fly_batch(args.controller, flights.subset(slice(0, n)), ctrl, vehicle, scen)
        wall = time.perf_counter() - t0
        rate = n * steps / wall
        rows.append({"what": f"batch N = {n}", "flights": n, "wall_s": wall,
                     "vehicle_steps_per_s": rate, "ratio_vs_single": rate / single_rate})
    doc = {"controller": args.controller, "scenario": "C", "steps_per_flight": steps,
           "threads": numba.get_num_threads(), "cpu_count": os.cpu_count(), "rows": rows}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(f"scenario C, {steps} steps per flight, controller {args.controller}, "
          f"{doc['threads']} numba threads")
    print(f"{'measurement':<42} {'wall s':>8} {'vehicle-steps/s':>16} {'vs single':>10}")
    for r in rows:
        print(f"{r['what']:<42} {r['wall_s']:8.2f} {r['vehicle_steps_per_s']:16.3e} "
              f"{r['ratio_vs_single']:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
