"""`asmc-offboard tune`: search the outer-loop gains on randomised flights, write a new config."""

from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime, timezone
from pathlib import Path

from asmc_offboard.cli.extras import optional
from asmc_offboard.config import load_controller, load_vehicle, read_yaml
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_SCENARIOS,
    DEFAULT_SWEEP,
    DEFAULT_TUNE,
    DEFAULT_VEHICLE,
)
from asmc_offboard.sim import sweep as S
from asmc_offboard.sim.scenarios import SCENARIO_NAMES, load_scenario


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("tune", help="tune gains by differential evolution on randomised flights",
                       description="Minimise p95 RMSE + chattering weight × thrust TV + failure "
                                   "penalty (configs/tune.yaml) over a sweep; write the tuned config "
                                   "and print before/after on a held-out seed.")
    p.add_argument("--scenario", choices=SCENARIO_NAMES, default="C")
    p.add_argument("--n", type=int, default=200, help="flights per objective evaluation (default 200)")
    p.add_argument("--budget", type=int, default=80, help="objective evaluations, rounded down to whole DE generations of 5 x len(params) (default 80)")
    p.add_argument("--seed", type=int, default=0, help="seed of the tuning flights and the optimiser")
    p.add_argument("--holdout-seed", type=int, default=None, help="seed of the held-out flights (default seed+1)")
    p.add_argument("--duration", type=float, default=None, help="override the scenario duration [s]")
    p.add_argument("--config", type=Path, default=None, help="starting controller config (default: the bundled controller.yaml)")
    p.add_argument("--tune-config", type=Path, default=None, help="tuning set-up (default: the bundled tune.yaml)")
    p.add_argument("--ranges", type=Path, default=None, help="ranges file (default: the bundled sweep.yaml)")
    p.add_argument("--out", type=Path, default=Path("out/tune/controller_tuned.yaml"),
                   help="where to write the tuned controller config")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.n < 1 or args.budget < 1:
        print("asmc-offboard tune: --n and --budget must be ≥ 1", file=sys.stderr)
        return 2
    from tqdm import tqdm  # only here: a progress bar is no part of flying

    T = optional("asmc_offboard.sim.tune", "tuning")
    # the defaults are resolved here, at the command line, and nowhere below it
    vehicle = load_vehicle(DEFAULT_VEHICLE)
    base_path = args.config or DEFAULT_CONTROLLER
    base = read_yaml(base_path)
    before_ctrl = load_controller(base_path)
    tune = T.load_tune_config(args.tune_config or DEFAULT_TUNE, base)
    scen = load_scenario(args.scenario, DEFAULT_SCENARIOS, nominal_mass_kg=vehicle.mass_kg)
    ranges = S.load_sweep_config(args.ranges or DEFAULT_SWEEP)
    train = S.sample_flights(ranges, scen, vehicle, args.n, args.seed)
    hold_seed = args.seed + 1 if args.holdout_seed is None else args.holdout_seed
    held = S.sample_flights(ranges, scen, vehicle, args.n, hold_seed)
    with tqdm(total=args.budget, desc="tune", unit="eval", file=sys.stderr, disable=None) as bar:
        def progress(count: int, best: float) -> None:
            bar.n = min(count, bar.total)
            bar.set_postfix(best=f"{best:.4f}")
            bar.refresh()
        x, j, used = T.optimise(base, tune, train, vehicle, scen, args.budget, args.seed,
                                args.duration, progress=progress)
    tuned = T.apply(base, tune, x)
    try:
        shown = Path(base_path).resolve().relative_to(Path.cwd())
    except ValueError:
        shown = Path(base_path)
    header = (f"# Tuned by `asmc-offboard tune` on {datetime.now(timezone.utc):%Y-%m-%d} from "
              f"{shown}: scenario {scen.name}, n = {args.n}, seed {args.seed}, {used} evaluations.\n"
              f"# Objective: p{tune.rmse_percentile:g} RMSE + {tune.chattering_weight:g} x median "
              f"thrust TV rate + {tune.failure_penalty:g} x failure rate. PROPOSED gains.\n")
    T.write_config(tuned, args.out, header)
    after_ctrl = load_controller(args.out)          # the file as written must validate
    rows = {}
    for label, ctrl in (("before", before_ctrl), ("after", after_ctrl)):
        sc = T.score(ctrl, tune, held, vehicle, scen, args.duration)
        rows[label] = {"objective": sc.objective, f"rmse_p{tune.rmse_percentile:g}_m": sc.rmse_p,
                       "thrust_tv_rate_median_n_s": sc.tv_rate_median_n_s,
                       "failure_rate": sc.failure_rate, "stats": sc.stats.to_dict()}
    doc = {"scenario": scen.name, "n": args.n, "seed": args.seed, "holdout_seed": hold_seed,
           "evaluations": used, "train_objective": j, "written": str(args.out),
           "gains": {p.key: float(v) for p, v in zip(tune.params, x)}, "holdout": rows}
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"tuned {len(tune.params)} gains with {used} evaluations of {args.n} flights "
          f"(scenario {scen.name}, seed {args.seed}); wrote {args.out}")
    for p, v in zip(tune.params, x):
        print(f"  {p.key:<28} {T.get_key(base, p.key):>8.4g} -> {v:8.4g}")
    print(f"held-out seed {hold_seed}:")
    print(f"  {'':<8} {'objective':>10} {'RMSE p' + format(tune.rmse_percentile, 'g'):>10} "
          f"{'TV N/s':>9} {'fail %':>7}")
    for label, r in rows.items():
        print(f"  {label:<8} {r['objective']:10.4f} {r[f'rmse_p{tune.rmse_percentile:g}_m']:10.4f} "
              f"{r['thrust_tv_rate_median_n_s']:9.2f} {100 * r['failure_rate']:7.1f}")
    return 0
