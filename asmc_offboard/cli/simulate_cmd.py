"""`asmc-offboard simulate`: fly the paper's scenarios in simulation, print and save metrics/figures."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from asmc_offboard.cli.extras import draw
from asmc_offboard.cli.paths import output_dir
from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, DEFAULT_SCENARIOS, DEFAULT_VEHICLE
from asmc_offboard.sim import metrics as M
from asmc_offboard.sim.report_data import flight_metrics
from asmc_offboard.sim.scenarios import SCENARIO_NAMES, load_scenario
from asmc_offboard.sim.simulate import ControllerKind, run_scenario


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="fly scenario A, B or C in simulation (metrics + figures)",
                       description="Fly one of the paper's scenarios with one or more controllers; "
                                   "print the metrics of docs/model.md, write metrics.json and figures.")
    p.add_argument("--scenario", choices=SCENARIO_NAMES, required=True)
    p.add_argument("--controller", nargs="+", default=["asmc", "benchmark"],
                   choices=[k.value for k in ControllerKind], help="controllers to fly (default: asmc benchmark)")
    p.add_argument("--out", type=Path, default=Path("out/simulate"), help="output folder")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON document")
    p.add_argument("--vehicle", type=Path, default=None, help="vehicle config (default: the bundled vehicle_os4.yaml)")
    p.add_argument("--config", type=Path, default=None, help="controller config (default: the bundled controller.yaml)")
    p.add_argument("--scenarios-file", type=Path, default=None, help="scenario definitions (default: the bundled scenarios.yaml)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    output_dir(args.out, "--out")  # before the simulation, not after it
    # the defaults are resolved here, at the command line, and nowhere below it
    vehicle = load_vehicle(args.vehicle or DEFAULT_VEHICLE)
    ctrl = load_controller(args.config or DEFAULT_CONTROLLER)
    scen = load_scenario(args.scenario, args.scenarios_file or DEFAULT_SCENARIOS,
                         nominal_mass_kg=vehicle.mass_kg)
    from tqdm import tqdm  # only here: a progress bar is no part of flying

    results, table_rows = {}, {}
    # The bar appears only if the run takes over a second (e.g. the kernels' first compilation).
    for name in tqdm(args.controller, desc=f"scenario {scen.name}", unit="controller", delay=1.0,
                     file=sys.stderr, disable=None):
        res = run_scenario(scen, name, vehicle, ctrl)
        results[name] = res
        table_rows[name] = flight_metrics(res, scen.steady_state_from_s,
                                          step_response=scen.reference_kind == "setpoint")
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {
        "scenario": scen.name, "description": scen.description, "dt_s": scen.dt_s,
        "duration_s": scen.duration_s, "steady_state_from_s": scen.steady_state_from_s,
        "controllers": {n: {**m.to_dict(), "failed": results[n].failed}
                        for n, m in table_rows.items()},
    }
    (args.out / "metrics.json").write_text(json.dumps(doc, indent=2))
    figures = draw(args.no_plots, "asmc_offboard.sim.plots", "plot_all", results, args.out,
                   f"Scenario {scen.name}:")
    if args.json:
        print(json.dumps(doc))
    else:
        print(f"Scenario {scen.name}: {scen.description} (Ts = {scen.dt_s * 1e3:g} ms, "
              f"steady state t ≥ {scen.steady_state_from_s:g} s)")
        print(M.table(table_rows))
        for n, r in results.items():
            if r.failed:
                print(f"WARNING: {n} failed (code {r.failed}) at t = {r.t_s[-1]:.2f} s")
        print(f"wrote {args.out / 'metrics.json'}" + (f" and {len(figures)} figures" if figures else ""))
    return 0
