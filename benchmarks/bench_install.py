"""Install size and the time from `fly` to the first setpoint on a fresh install.

Builds the wheel from this checkout, installs it into fresh venvs outside the checkout (the lean
flight install, and with the `analysis` extra), measures each venv's site-packages, then from
another folder runs ``asmc-offboard fly hover --speedup 5`` against the embedded mock twice: the
first run on the fresh install pays the one-off numba compilation (kernels are cached in
site-packages after), the second is what every later start costs. "First setpoint" is the wall
time of the first SET_ATTITUDE_TARGET the controller sent, read from the flight's tlog (its
8-byte timestamps are wall-clock µs), minus the moment the `fly` process was started.

    .venv/bin/python benchmarks/bench_install.py            # table
    .venv/bin/python benchmarks/bench_install.py --json     # one JSON document

Needs the package registry (pip installs the dependencies) and runs under the machine lock.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(argv: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(argv, check=True, capture_output=True, text=True, **kw)


def tree_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file() and not f.is_symlink())


def build_wheel(work: Path) -> Path:
    files = run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT)
    src = work / "src"
    for rel in files.stdout.splitlines():
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            (src / rel).write_bytes((ROOT / rel).read_bytes())
    run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(work / "dist"),
         str(src)])
    return next((work / "dist").glob("asmc_offboard-*.whl"))


def install(work: Path, name: str, requirement: str) -> Path:
    venv = work / name
    run([sys.executable, "-m", "venv", str(venv)])
    run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", requirement])
    return venv


def site_packages(venv: Path) -> Path:
    return next((venv / "lib").glob("python3*/site-packages"))


def first_setpoint_wall_s(tlog: Path) -> float:
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(tlog))
    msg = conn.recv_match(type="SET_ATTITUDE_TARGET")
    if msg is None:
        raise RuntimeError(f"{tlog}: no SET_ATTITUDE_TARGET")
    return float(msg._timestamp)


def fly_once(venv: Path, cwd: Path, tag: str) -> dict:
    log = cwd / f"flight-{tag}"
    t0 = time.time()
    run([str(venv / "bin" / "asmc-offboard"), "fly", "hover", "--speedup", "5", "--quiet",
         "--log", str(log)], cwd=cwd)
    total = time.time() - t0
    return {"to_first_setpoint_s": first_setpoint_wall_s(log / "flight.tlog") - t0,
            "whole_flight_s": total}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="asmc-bench-install-") as tmp:
        work = Path(tmp)
        wheel = build_wheel(work)
        lean = install(work, "lean", str(wheel))
        full = install(work, "full", f"{wheel}[analysis]")
        elsewhere = work / "elsewhere"
        elsewhere.mkdir()
        env_note = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
        doc = {
            "wheel": wheel.name, "wheel_kB": wheel.stat().st_size / 1e3,
            "site_packages_MB": {"lean": tree_bytes(site_packages(lean)) / 1e6,
                                 "analysis": tree_bytes(site_packages(full)) / 1e6},
            "fly_hover_speedup5": {"fresh_install": fly_once(lean, elsewhere, "1"),
                                   "second_start": fly_once(lean, elsewhere, "2")},
            **env_note,
        }
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"wheel {doc['wheel']}: {doc['wheel_kB']:.0f} kB")
    for k, v in doc["site_packages_MB"].items():
        print(f"site-packages, {k:8s}: {v:7.1f} MB (pip itself included)")
    for k, v in doc["fly_hover_speedup5"].items():
        print(f"fly -> first setpoint, {k:13s}: {v['to_first_setpoint_s']:6.2f} s "
              f"(whole hover flight {v['whole_flight_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
