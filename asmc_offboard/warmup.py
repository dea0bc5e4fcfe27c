"""Compile (and cache on disk) every numba kernel with the argument types the package uses.

numba caches compiled code next to the sources; the first process that needs a kernel pays its
compilation (tens of seconds for the simulator). Run `python -m asmc_offboard.warmup` once after
installing so that the CLI, the mock vehicle and the tests start fast; the test suite does it
itself at session start.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

FIRST_RUN_NOTICE = ("asmc-offboard: first run here: the numba kernels compile once and are "
                    "cached (~1 min); later runs start in seconds")


def _stamp() -> Path:
    """The per-user file that says the notice was shown (kernels compiled) for this version."""
    from asmc_offboard import __version__

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "asmc-offboard" / f"first-run-{__version__}"


def first_run_notice(stream=None) -> bool:
    """Print FIRST_RUN_NOTICE once per user and version (True when printed). Never fails a
    command: an unwritable cache folder only means the notice may show again."""
    stamp = _stamp()
    if stamp.exists():
        return False
    print(FIRST_RUN_NOTICE, file=stream or sys.stderr, flush=True)
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.touch()
    except OSError:
        pass
    return True


def warm_up() -> float:
    """Exercise every compiled entry point once; returns the seconds it took."""
    t0 = time.perf_counter()
    from asmc_offboard.config import load_controller, load_vehicle
    from asmc_offboard.config.bundled import (
        DEFAULT_CONTROLLER,
        DEFAULT_SCENARIOS,
        DEFAULT_SWEEP,
        DEFAULT_VEHICLE,
    )
    from asmc_offboard.control.asmc import InnerAsmc, OuterAsmc
    from asmc_offboard.control.trajectories import rising_circle
    from asmc_offboard.sim.scenarios import load_scenario
    from asmc_offboard.sim.simulate import ControllerKind, run_scenario
    from asmc_offboard.sim.sweep import fly_batch, load_sweep_config, sample_flights
    from asmc_offboard.sim.vehicle_sim import InnerLoopKind, VehicleSim

    # the bundled configs: an entry point (python -m asmc_offboard.warmup), named explicitly
    vehicle, ctrl = load_vehicle(DEFAULT_VEHICLE), load_controller(DEFAULT_CONTROLLER)
    scen = dataclasses.replace(load_scenario("C", DEFAULT_SCENARIOS, nominal_mass_kg=vehicle.mass_kg),
                               duration_s=0.01)
    for kind in ControllerKind:
        run_scenario(scen, kind, vehicle, ctrl)
    fly_batch("asmc", sample_flights(load_sweep_config(DEFAULT_SWEEP), scen, vehicle, 2, 0), ctrl,
              vehicle, scen)
    for inner in InnerLoopKind:
        sim = VehicleSim(vehicle, ctrl, inner=inner)
        for command in (lambda: sim.command_position((0, 0, 1)),
                        lambda: sim.command_attitude(0, 0, 0, 6.0),
                        lambda: sim.command_body_rates((0, 0, 0), 6.0),
                        lambda: sim.command_torques(6.0, (0, 0, 0)),
                        sim.command_motors_off):
            command()
            sim.advance(0.002)
            sim.state()
    ref = rising_circle()(0.0)
    for kind in ControllerKind:
        OuterAsmc(ctrl, vehicle, kind).update((0, 0, 0), (0, 0, 0), ref, 0.0, 0.01)
        InnerAsmc(ctrl, vehicle, kind).update((0, 0, 0), (0, 0, 0), 0.0, 0.0, 0.0, 6.0, 0.001)
    return time.perf_counter() - t0


def main() -> int:
    first_run_notice()
    print(f"asmc-offboard kernels ready ({warm_up():.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
