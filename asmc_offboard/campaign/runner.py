"""Fly a campaign: every (target, mission, controller, run), one flight at a time, each by running
``asmc-offboard fly`` in its own process with its own log folder (docs/campaign.md).

Resumable: a flight whose folder already holds a finished meta.json (an exit reason and rows: it
flew) is not flown again unless ``force``; one refused before it flew (no rows) or interrupted
is flown again.
Each flight also leaves ``campaign_flight.json`` (the command, its exit code, wall time, the last
lines it printed) and ``fly.out`` (all it printed). Ctrl-C: the flight in progress gets one SIGINT
(fly lands, as at its own terminal), the campaign waits for it, stops the autopilot it started and
re-raises; a second Ctrl-C is passed on too (fly stops waiting for the landing).

A target's ``launch`` starts its autopilot per flight, or once per target (``per: target``) and
reuses it while it runs and each flight finishes (landed and disarmed); after a flight that did
not finish it is started afresh, as the vehicle may still be in the air.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, nullcontext
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from asmc_offboard.campaign.config import Campaign, Target, resolve_mission
from asmc_offboard.campaign.sitl import SitlProcess
from asmc_offboard.flight.log import META_NAME

FLIGHT_RECORD = "campaign_flight.json"
FLY_OUTPUT = "fly.out"
LAND_WAIT_S = 120.0      # after Ctrl-C: time for fly to land and hand back before it is killed
ABORT_WAIT_S = 15.0      # after a second Ctrl-C
TAIL_LINES = 6


@dataclass(frozen=True)
class FlightSpec:
    """One flight of the campaign and its log folder."""

    target: Target
    mission: str        # as the campaign file names it
    controller: str
    run: int            # 1 .. runs
    folder: Path

    @property
    def mission_key(self) -> str:
        return Path(self.mission).stem


def plan(campaign: Campaign, out: Path) -> list[FlightSpec]:
    """Every flight, grouped by target (one autopilot instance can serve a target), then by run,
    mission and controller: the controllers of one run fly back to back, so a drift of the
    autopilot over the campaign falls on all of them alike."""
    specs = []
    for target in campaign.targets:
        for run in range(1, campaign.runs + 1):
            for mission in target.missions:
                for ctrl in campaign.controllers:
                    folder = out / target.name / Path(mission).stem / ctrl / f"run-{run}"
                    specs.append(FlightSpec(target, mission, ctrl, run, folder))
    return specs


def finished(folder: Path) -> bool:
    """The folder holds a flight that flew to an end of its own: meta.json with an exit reason
    and rows. One interrupted (the campaign's Ctrl-C or its flight timeout) is flown again."""
    try:
        meta = json.loads((folder / META_NAME).read_text())
    except (OSError, ValueError):
        return False
    return (meta.get("exit_reason") not in (None, "", "interrupted")
            and int(meta.get("rows") or 0) > 0)


def fly_argv(spec: FlightSpec, campaign_dir: Path) -> list[str]:
    t = spec.target
    argv = [sys.executable, "-P", "-m", "asmc_offboard", "fly",
            str(resolve_mission(spec.mission, campaign_dir)), "--controller", spec.controller,
            "--autopilot", t.autopilot, "--level", t.level, "--log", str(spec.folder), "--quiet"]
    argv += ["--connect", t.connect] if t.connect is not None else ["--speedup", f"{t.speedup:g}"]
    return argv + list(t.fly_args)


def _tail(path: Path, lines: int = TAIL_LINES) -> list[str]:
    try:
        return path.read_text(errors="replace").splitlines()[-lines:]
    except OSError:
        return []


def _wait(proc: subprocess.Popen, timeout_s: float) -> int | None:
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return None


def _land_then_kill(proc: subprocess.Popen) -> None:
    """After an interrupt or a timeout: SIGINT to fly (it lands), then wait; a second Ctrl-C
    passes a second SIGINT on; SIGKILL to its group as the last resort."""
    for sig, wait_s in ((signal.SIGINT, LAND_WAIT_S), (signal.SIGINT, ABORT_WAIT_S)):
        try:
            if proc.poll() is None:
                os.kill(proc.pid, sig)
            if _wait(proc, wait_s) is not None:
                return
        except KeyboardInterrupt:
            continue
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10.0)


def fly_one(spec: FlightSpec, campaign_dir: Path, say: Callable[[str], None]) -> dict:
    """Run fly for one flight; returns (and writes) its campaign_flight.json record."""
    argv = fly_argv(spec, campaign_dir)
    spec.folder.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    started = time.time()
    timed_out = interrupted = False
    with open(spec.folder / FLY_OUTPUT, "w", encoding="utf-8") as out:
        # its own session: the terminal's Ctrl-C reaches the campaign only, which passes it on
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            code = _wait(proc, spec.target.flight_timeout_s)
            if code is None:
                timed_out = True
                say(f"  {spec.folder}: still flying after {spec.target.flight_timeout_s:g} s "
                    "(flight_timeout_s): interrupting it")
                _land_then_kill(proc)
        except KeyboardInterrupt:
            interrupted = True
            say(f"  interrupted: fly lands ({spec.folder}) ...")
            _land_then_kill(proc)
    record = {"argv": argv, "exit_code": proc.returncode, "wall_s": time.monotonic() - t0,
              "started_unix_s": started, "timed_out": timed_out, "interrupted": interrupted,
              "output_tail": _tail(spec.folder / FLY_OUTPUT)}
    (spec.folder / FLIGHT_RECORD).write_text(json.dumps(record, indent=2) + "\n")
    if interrupted:
        raise KeyboardInterrupt
    return record


def _restart_reason(shared: SitlProcess | None, previous: FlightSpec | None) -> str | None:
    """Why a target's shared autopilot must be (re)started before the next flight, or None: it
    is reused only while it runs and the last flight finished (landed, disarmed); after a
    breach or a lost link it may still be flying, and the next flight would find it armed."""
    if shared is None:
        return ""
    if not shared.alive():
        return " again (it exited)"
    if previous is not None and not _landed(previous.folder):
        return " again (the last flight did not finish: it may still be airborne)"
    return None


ARMED_RETRIES = 6     # a flight refused because the vehicle was still armed is flown again...
ARMED_RETRY_S = 10.0  # ...this long after


def _refused_as_armed(folder: Path) -> bool:
    """fly refused the flight, touching nothing, because the vehicle was already armed."""
    try:
        meta = json.loads((folder / META_NAME).read_text())
    except (OSError, ValueError):
        return False
    return str(meta.get("exit_detail", "")).startswith("VehicleAlreadyArmed")


def _landed(folder: Path) -> bool:
    try:
        meta = json.loads((folder / META_NAME).read_text())
    except (OSError, ValueError):
        return False
    return meta.get("exit_reason") == "finished"


def _by_target(specs: list[FlightSpec]) -> Iterator[tuple[Target, list[FlightSpec]]]:
    seen: dict[str, list[FlightSpec]] = {}
    targets: dict[str, Target] = {}
    for s in specs:
        seen.setdefault(s.target.name, []).append(s)
        targets[s.target.name] = s.target
    for name, group in seen.items():
        yield targets[name], group


def fly_campaign(campaign: Campaign, out: Path, force: bool = False,
                 say: Callable[[str], None] = print, sleep: Callable[[float], None] = time.sleep,
                 ) -> dict[str, int]:
    """Fly what is left of the campaign; returns counts {'flown', 'skipped'}."""
    campaign_dir = Path(campaign.source).resolve().parent
    specs = plan(campaign, out)
    counts = {"flown": 0, "skipped": 0}
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    for target, group in _by_target(specs):
        todo = [s for s in group if force or not finished(s.folder)]
        counts["skipped"] += len(group) - len(todo)
        if not todo:
            continue
        say(f"target {target.name}: {len(todo)} flights to fly ({len(group) - len(todo)} "
            "already flown)")
        launch = target.launch
        sitl_dir = out / target.name / "sitl"
        with ExitStack() as stack:
            shared: SitlProcess | None = None

            def restart(old: SitlProcess | None, why: str) -> SitlProcess:
                """Stop the target's shared autopilot (if any) and start the next one."""
                n = 1 if old is None else int(old.workdir.name.rsplit("-", 1)[-1]) + 1
                if old is not None:
                    old.stop()
                say(f"  starting the autopilot of {target.name}{why} (ready after "
                    f"{launch.ready_after_s:g} s)")
                return stack.enter_context(SitlProcess(
                    launch, campaign_dir, sitl_dir / f"{stamp}-{n}",
                    sitl_dir / f"{stamp}-{n}.log", sleep))
            for k, spec in enumerate(todo):
                if k and target.between_flights_s:
                    sleep(target.between_flights_s)
                why = _restart_reason(shared, todo[k - 1] if k else None)
                if launch is not None and launch.per == "target" and why is not None:
                    shared = restart(shared, why)
                if force and spec.folder.exists():
                    shutil.rmtree(spec.folder)
                per_flight = (SitlProcess(launch, campaign_dir,
                                          sitl_dir / f"{stamp}-{spec.folder.parent.name}-"
                                                     f"{spec.mission_key}-{spec.folder.name}",
                                          spec.folder.parent / f"{spec.folder.name}.sitl.log",
                                          sleep)
                              if launch is not None and launch.per == "flight" else nullcontext())
                say(f"  [{k + 1}/{len(todo)}] {spec.mission_key} {spec.controller} run "
                    f"{spec.run} -> {spec.folder}")
                with per_flight:
                    rec = fly_one(spec, campaign_dir, say)
                    for _ in range(ARMED_RETRIES):
                        if not _refused_as_armed(spec.folder):
                            break
                        # the last flight handed back in LAND and the vehicle is still coming
                        # down (real ArduPilot in a 10 m/s wind: longer than between_flights_s);
                        # fly refuses an armed vehicle, so wait and ask again
                        say(f"      the vehicle is still armed from the last flight: flying again "
                            f"in {ARMED_RETRY_S:g} s")
                        sleep(ARMED_RETRY_S)
                        rec = fly_one(spec, campaign_dir, say)
                if (_refused_as_armed(spec.folder) and shared is not None
                        and launch is not None and launch.per == "target"):
                    # still armed after a minute (real ArduPilot SITL in LAND on the ground,
                    # its land detector never satisfied): a fresh instance, and fly again
                    shared = restart(shared, " again (the vehicle stayed armed)")
                    rec = fly_one(spec, campaign_dir, say)
                counts["flown"] += 1
                say(f"      exit code {rec['exit_code']} after {rec['wall_s']:.0f} s"
                    + (f": {rec['output_tail'][-1]}" if rec["output_tail"]
                       and rec["exit_code"] else ""))
    return counts
