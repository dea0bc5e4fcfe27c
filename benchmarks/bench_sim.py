"""Speed of the simulator and the controller step, as ratios against an interpreted baseline.

Measured in one run:
- compiled: scenario C (40 s simulated, physics 1 kHz, RK4) per controller, wall time and the
  real-time factor; the controller step alone in a compiled loop and through the Python API
  (`OuterAsmc.update`, what the offboard loop pays per cycle).
- baseline: the very same source with numba's JIT disabled (NUMBA_DISABLE_JIT=1), i.e. a plain
  per-step Python/numpy implementation of the identical algorithm, in a child process started by
  this script. It is slow, so it flies a shorter segment and is reported per step.

Usage: python benchmarks/bench_sim.py [--json] [--baseline-seconds 1.0] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from asmc_offboard.core.loops import controller_step

CONTROLLERS = ("asmc", "benchmark", "pid")


def _setup():
    from asmc_offboard.config import load_controller, load_vehicle
    from asmc_offboard.config.bundled import DEFAULT_CONTROLLER, DEFAULT_SCENARIOS, DEFAULT_VEHICLE
    from asmc_offboard.sim.scenarios import load_scenario
    vehicle = load_vehicle(DEFAULT_VEHICLE)  # the bundled configs, named explicitly
    return (vehicle, load_controller(DEFAULT_CONTROLLER),
            load_scenario("C", DEFAULT_SCENARIOS, nominal_mass_kg=vehicle.mass_kg))


def time_scenario(seconds: float | None, repeat: int) -> dict:
    """Wall time per controller of scenario C (optionally truncated to `seconds`)."""
    import dataclasses

    from asmc_offboard.sim.simulate import run_scenario
    vehicle, ctrl, scen = _setup()
    if seconds is not None:
        scen = dataclasses.replace(scen, duration_s=seconds)
    out = {}
    for name in CONTROLLERS:
        run_scenario(dataclasses.replace(scen, duration_s=0.01), name, vehicle, ctrl)  # warm-up / compile
        best = float("inf")
        for _ in range(repeat):
            t0 = time.perf_counter()
            run_scenario(scen, name, vehicle, ctrl)
            best = min(best, time.perf_counter() - t0)
        steps = int(round(scen.duration_s / scen.dt_s))
        out[name] = {"wall_s": best, "sim_s": scen.duration_s, "steps": steps,
                     "us_per_step": best / steps * 1e6, "realtime_factor": scen.duration_s / best}
    return out


def _controller_loop(kind, cs, cp, chp, xm, refs, u, w, att):
    for k in range(refs.shape[0]):
        controller_step(kind, cs, cp, chp, xm, refs[k], 1e-3, u, w, att)


def time_controller_step(n: int) -> dict:
    """Controller step cost: the kernel alone, and the Python-facing OuterAsmc.update."""
    from asmc_offboard.config.packing import pack_channels, pack_controller
    from asmc_offboard.control.asmc import OuterAsmc
    from asmc_offboard.control.trajectories import rising_circle
    from asmc_offboard.core import layout as L
    vehicle, ctrl, _ = _setup()
    cp, chp = pack_controller(ctrl, vehicle), pack_channels(ctrl)
    ref = rising_circle()
    refs = ref.sample(np.arange(n) * 1e-3)
    xm = np.zeros(12)
    u, w, att = np.zeros(4), np.zeros(4), np.zeros(9)
    out = {}
    from numba import njit
    loop = njit(_controller_loop)   # a compiled loop: the step's own cost, no call overhead
    for name, kind in (("asmc", L.KIND_ASMC), ("benchmark", L.KIND_BENCHMARK), ("pid", L.KIND_PID)):
        cs = np.zeros(L.NCS)
        loop(kind, cs, cp, chp, xm, refs[:2], u, w, att)   # compile
        t0 = time.perf_counter()
        loop(kind, cs, cp, chp, xm, refs, u, w, att)
        out[name] = {"us_per_step": (time.perf_counter() - t0) / n * 1e6}
    outer = OuterAsmc(ctrl, vehicle)
    samples = [ref(k * 1e-3) for k in range(min(n, 2000))]
    outer.update((0, 0, 0), (0, 0, 0), samples[0], 0.0, 1e-3)
    t0 = time.perf_counter()
    for s in samples:
        outer.update((0, 0, 0), (0, 0, 0), s, 0.0, 1e-3)
    out["outer_asmc_update_python_api"] = {"us_per_step": (time.perf_counter() - t0) / len(samples) * 1e6}
    return out


def run_baseline(seconds: float, n_ctrl: int) -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    cmd = [sys.executable, __file__, "--as-baseline", "--baseline-seconds", str(seconds),
           "--ctrl-steps", str(n_ctrl)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800, check=True)
    return json.loads(proc.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-seconds", type=float, default=1.0,
                    help="simulated seconds the interpreted baseline flies (default 1)")
    ap.add_argument("--ctrl-steps", type=int, default=20000)
    ap.add_argument("--as-baseline", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.as_baseline:
        print(json.dumps({"scenario": time_scenario(args.baseline_seconds, 1),
                          "controller": time_controller_step(min(args.ctrl_steps, 2000))}))
        return 0
    compiled = {"scenario": time_scenario(None, args.repeat),
                "controller": time_controller_step(args.ctrl_steps)}
    base = run_baseline(args.baseline_seconds, args.ctrl_steps)
    rows = []
    for name in CONTROLLERS:
        c, b = compiled["scenario"][name], base["scenario"][name]
        rows.append({"what": f"scenario C, {name}", "compiled_us_per_step": c["us_per_step"],
                     "baseline_us_per_step": b["us_per_step"],
                     "speedup": b["us_per_step"] / c["us_per_step"],
                     "compiled_wall_s_40s": c["wall_s"], "realtime_factor": c["realtime_factor"]})
    for name in compiled["controller"]:
        c = compiled["controller"][name]["us_per_step"]
        b = base["controller"][name]["us_per_step"]
        rows.append({"what": f"controller step, {name}", "compiled_us_per_step": c,
                     "baseline_us_per_step": b, "speedup": b / c})
    doc = {"python": sys.version.split()[0], "cpu_count": os.cpu_count(), "rows": rows}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(f"{'measurement':<44} {'compiled µs':>12} {'baseline µs':>12} {'speedup':>9} {'× real time':>12}")
    for r in rows:
        rt = f"{r['realtime_factor']:12.0f}" if "realtime_factor" in r else ""
        print(f"{r['what']:<44} {r['compiled_us_per_step']:12.3f} {r['baseline_us_per_step']:12.1f} "
              f"{r['speedup']:9.0f} {rt:>12}")
    print("baseline = the same source with NUMBA_DISABLE_JIT=1 (plain per-step Python/numpy), "
          "same run; per-step times; scenario rows include physics (RK4) + controller + logging")
    return 0


if __name__ == "__main__":
    sys.exit(main())
