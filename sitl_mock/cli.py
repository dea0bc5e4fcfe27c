"""`sitl-mock`: run the mock vehicle from the command line until SIGINT / SIGTERM.

Examples::

    sitl-mock --autopilot px4 --connect udpout:127.0.0.1:14540 --speedup 5
    sitl-mock --autopilot ardupilot --connect tcpin:127.0.0.1:5760 --scenario C --inner pid
    sitl-mock --autopilot ardupilot --connect /dev/pts/3,57600     # a serial device (pty_relay)

On exit it prints one JSON line of counters (received, dropped by reason, overruns, sim time)
to stdout, so scripts can check what the vehicle saw.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_REALISM,
    DEFAULT_SCENARIOS,
    DEFAULT_VEHICLE,
)
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.sim.vehicle_sim import InnerLoopKind
from sitl_mock.options import NOISE_KEYS, SCENARIOS, MockOptions
from sitl_mock.signing import load_key
from sitl_mock.telemetry import Home
from sitl_mock.vehicle import MockVehicle


def _noise(text: str) -> dict[str, float]:
    """'0.01' (every channel) or 'pos_m=0.01,att_rad=0.002'."""
    text = text.strip()
    try:
        if "=" not in text:
            return {k: float(text) for k in NOISE_KEYS}
        out = {}
        for part in text.split(","):
            key, val = part.split("=")
            out[key.strip()] = float(val)
        return out
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--noise {text!r}: a number or key=value pairs with keys {', '.join(NOISE_KEYS)}"
        ) from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sitl-mock", description=__doc__.split("\n\n")[0])
    p.add_argument("--autopilot", choices=[k.value for k in AutopilotKind], default="px4")
    p.add_argument("--connect", action="append", default=None, metavar="CONN",
                   help="pymavlink connection string or serial device /dev/DEVICE[,BAUD] "
                        "(default 115200 baud), repeatable (default: PX4 "
                        "udpout:127.0.0.1:14540, ArduPilot tcpin:127.0.0.1:5760)")
    p.add_argument("--speedup", type=float, default=1.0, help="sim seconds per wall second")
    p.add_argument("--scenario", choices=SCENARIOS, default="none",
                   help="payload/disturbance profile from configs/scenarios.yaml")
    p.add_argument("--inner", choices=[k.value for k in InnerLoopKind], default="asmc",
                   help="the vehicle's own attitude loop")
    p.add_argument("--ideal", action="store_true",
                   help="the ideal vehicle: no realism model (no drag, motor or attitude-loop "
                        "lag, estimate error or telemetry grid); default: configs/realism.yaml")
    p.add_argument("--realism", type=Path, default=None, metavar="YAML",
                   help="realism model file (default configs/realism.yaml)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise", type=_noise, default=None,
                   help="sensor noise std: one number or e.g. pos_m=0.01,att_rad=0.002")
    p.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="MAVLink 2 signing key file (32 bytes, 64 hex chars or a passphrase)")
    p.add_argument("--home", type=str, default=None, metavar="LAT,LON,ALT")
    p.add_argument("--ready-after", type=float, default=None, metavar="S",
                   help="sim seconds until GPS/EKF/home are valid (PX4 2, ArduPilot 5)")
    p.add_argument("--tick-ms", type=float, default=2.0, help="autopilot tick [ms]")
    p.add_argument("--lockstep", action="store_true",
                   help="while a companion flies the vehicle, hold the clock for its answer to "
                        "each position sample instead of running free (the speed-up becomes a "
                        "ceiling; docs/mock.md)")
    p.add_argument("--lockstep-lead-ms", type=float, default=20.0, metavar="MS",
                   help="lockstep: sim time the clock may run past an unanswered sample "
                        "(default 20)")
    p.add_argument("--lockstep-timeout", type=float, default=0.15, metavar="S",
                   help="lockstep: wall seconds a hold may last before the clock runs free "
                        "until the next setpoint (default 0.15)")
    p.add_argument("--wait-for-client", choices=("auto", "yes", "no"), default="auto")
    p.add_argument("--log", type=Path, default=None, metavar="CSV",
                   help="trajectory CSV (every --log-every s of sim time) and CSV.events")
    p.add_argument("--log-every", type=float, default=0.01, metavar="S")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after this much simulated time")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--position-jump", type=_time_and_amount("--position-jump", "T:DX", "20:1.5"),
                   default=None, metavar="T:DX",
                   help="fault injection: from sim time T s on, report the position DX m "
                        "further north (an estimator reset or a spoofer at our address)")
    p.add_argument("--position-reset",
                   type=_time_and_amount("--position-reset", "T:DX", "9:0.6"), default=None, metavar="T:DX",
                   help="--position-jump as an estimator reset: counted in "
                        "ODOMETRY.reset_counter (as PX4's EKF2 counts a GPS position reset)")
    p.add_argument("--yaw-reset", type=_time_and_amount("--yaw-reset", "T:DEG", "12:8"),
                   default=None, metavar="T:DEG",
                   help="an estimator reset: until sim time T s the reported yaw is DEG off, "
                        "then corrected and counted in ODOMETRY.reset_counter (as PX4's EKF2)")
    return p


def _time_and_amount(flag: str, form: str, example: str):  # noqa: ANN202
    """An argparse type for FLAG T:X (sim time s, an amount), naming the flag when wrong."""
    def parse(text: str) -> tuple[float, float]:
        try:
            at, amount = (float(v) for v in text.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{flag} {text!r}: expected {form}, e.g. "
                                             f"{example}") from None
        return at, amount
    return parse


def bundled_configs() -> dict[str, Path]:
    """The bundled default configs as `MockOptions` fields: what `sitl-mock` flies (the one place
    the mock resolves defaults; an in-process mock passes them, or its own, explicitly)."""
    return {"vehicle_path": DEFAULT_VEHICLE, "controller_path": DEFAULT_CONTROLLER,
            "scenarios_path": DEFAULT_SCENARIOS, "realism_path": DEFAULT_REALISM}


def options_from_args(a: argparse.Namespace) -> MockOptions:
    key = load_key(a.signing_key) if a.signing_key is not None else None
    wait = {"auto": None, "yes": True, "no": False}[a.wait_for_client]
    configs = bundled_configs()
    if a.realism is not None:
        configs["realism_path"] = a.realism
    return MockOptions(**configs,
        autopilot=AutopilotKind(a.autopilot), connect=tuple(a.connect or ()), speedup=a.speedup,
        scenario=a.scenario, inner=InnerLoopKind(a.inner), seed=a.seed,
        noise_std=a.noise or {}, signing_key=key,
        home=Home.parse(a.home) if a.home else None, ready_after_s=a.ready_after,
        tick_s=a.tick_ms / 1000.0, wait_for_client=wait, log_path=a.log,
        log_every_s=a.log_every, system_id=a.sysid, max_sim_s=a.duration,
        position_jump=a.position_reset or a.position_jump,
        position_jump_counted=a.position_reset is not None, yaw_reset=a.yaw_reset,
        realism=not a.ideal, lockstep=a.lockstep, lockstep_lead_s=a.lockstep_lead_ms / 1000.0,
        lockstep_timeout_s=a.lockstep_timeout)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        opts = options_from_args(args)
        vehicle = MockVehicle(opts)
        vehicle.open()
    except (ValueError, OSError) as exc:
        print(f"sitl-mock: {exc}", file=sys.stderr)
        return 2

    def _on_signal(signum: int, _frame: object) -> None:
        vehicle.request_stop()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    print(f"sitl-mock: {opts.autopilot.value} on {', '.join(opts.connect)} "
          f"speedup {opts.speedup:g}, {'realism model' if opts.realism else 'ideal vehicle'}",
          file=sys.stderr, flush=True)
    try:
        vehicle.run()
    finally:
        vehicle.close()
        summary = vehicle.counters()
        summary["sim_time_s"] = round(vehicle.sim_time_s, 4)
        print(json.dumps(summary, sort_keys=True), flush=True)
    return 0
