"""The campaign file (docs/campaign.md): targets, their disturbance missions, controllers, runs.

Validated into frozen dataclasses with the one YAML validator (config.Section): a bad value
raises ConfigError naming the file, the dotted key and what is allowed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from asmc_offboard.config import Section, read_yaml
from asmc_offboard.config.bundled import mission_path
from asmc_offboard.errors import ConfigError, MissionError
from asmc_offboard.sim.disturbance_metrics import Windows

CONTROLLERS = ("asmc", "pid", "benchmark", "autopilot")
AUTOPILOTS = ("px4", "ardupilot")
LEVELS = ("attitude", "rates")
LAUNCH_PER = ("flight", "target")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Launch:
    """How to start a fresh autopilot (SITL) for a target, and when it is ready."""

    command: tuple[str, ...]
    cwd: str | None              # None: a fresh empty folder per start, under the output
    env: tuple[tuple[str, str], ...]
    ready_after_s: float         # wait this long after the start before flying
    per: str                     # "flight": a fresh instance per flight; "target": one for all
    stop_timeout_s: float


@dataclass(frozen=True)
class Target:
    name: str
    autopilot: str
    connect: str | None          # None: fly's embedded mock
    speedup: float               # the embedded mock's only
    level: str
    launch: Launch | None
    between_flights_s: float
    fly_args: tuple[str, ...]
    missions: tuple[str, ...]    # as given (bundled names or paths)
    flight_timeout_s: float


@dataclass(frozen=True)
class Campaign:
    source: str
    runs: int
    controllers: tuple[str, ...]
    targets: tuple[Target, ...]
    output: Path
    windows: Windows


def _strings(sec: Section, name: str, default: tuple[str, ...] | None = None,
             allowed: tuple[str, ...] | None = None, min_len: int = 0) -> tuple[str, ...]:
    if name not in sec.data and default is not None:
        return default
    value = sec.data.get(name)
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise sec.fail(sec.key(name), f"must be a list of strings, got {value!r}")
    if len(value) < min_len:
        raise sec.fail(sec.key(name), f"must list at least {min_len}, got none")
    if allowed is not None:
        for v in value:
            if v not in allowed:
                raise sec.fail(sec.key(name), f"{v!r} is not allowed; allowed: "
                               + ", ".join(allowed))
    if len(set(value)) != len(value):
        raise sec.fail(sec.key(name), f"lists a name twice: {value}")
    return tuple(value)


def _launch(sec: Section) -> Launch:
    sec.reject_unknown({"command", "cwd", "env", "ready_after_s", "per", "stop_timeout_s"})
    env = sec.data.get("env", {})
    if not isinstance(env, dict) or not all(isinstance(k, str) and isinstance(v, (str, int, float))
                                            for k, v in env.items()):
        raise sec.fail(sec.key("env"), f"must be a mapping of names to strings, got {env!r}")
    cwd = sec.data.get("cwd")
    if cwd is not None and not isinstance(cwd, str):
        raise sec.fail(sec.key("cwd"), f"must be a folder path, got {cwd!r}")
    return Launch(command=_strings(sec, "command", min_len=1), cwd=cwd,
                  env=tuple((k, str(v)) for k, v in env.items()),
                  ready_after_s=sec.number("ready_after_s", 0.0, 600.0, default=5.0),
                  per=sec.choice("per", LAUNCH_PER, "flight"),
                  stop_timeout_s=sec.number("stop_timeout_s", 0.5, 120.0, default=10.0))


def _target(sec: Section, check_missions: bool, here: Path) -> Target:
    sec.reject_unknown({"name", "autopilot", "connect", "speedup", "level", "launch",
                        "between_flights_s", "fly_args", "missions", "flight_timeout_s"})
    name = sec.text("name")
    if not _NAME.match(name):
        raise sec.fail(sec.key("name"), f"= {name!r}: letters, digits, '_', '-', '.' only "
                                        "(it names a folder)")
    connect = sec.data.get("connect")
    if connect is not None and not isinstance(connect, str):
        raise sec.fail(sec.key("connect"), f"must be a connection URL, got {connect!r}")
    launch = _launch(sec.section("launch")) if sec.has("launch") else None
    if launch is not None and connect is None:
        raise sec.fail(sec.key("launch"), "needs 'connect' (the URL of the autopilot it "
                                          "starts); without it fly starts its own mock")
    if connect is not None and sec.has("speedup"):
        raise sec.fail(sec.key("speedup"), "applies to the embedded mock only (no 'connect')")
    missions = _strings(sec, "missions", min_len=1)
    if check_missions:
        for k, m in enumerate(missions):
            try:
                resolve_mission(m, here)
            except MissionError as exc:
                raise sec.fail(f"{sec.key('missions')}[{k}]", str(exc)) from None
    return Target(
        name=name, autopilot=sec.choice("autopilot", AUTOPILOTS), connect=connect,
        speedup=sec.number("speedup", 0.1, 20.0, default=1.0),
        level=sec.choice("level", LEVELS, "attitude"), launch=launch,
        between_flights_s=sec.number("between_flights_s", 0.0, 3600.0, default=0.0),
        fly_args=_strings(sec, "fly_args", default=()), missions=missions,
        flight_timeout_s=sec.number("flight_timeout_s", 10.0, 7200.0, default=1200.0))


def _windows(sec: Section) -> Windows:
    sec.reject_unknown({"after_s", "before_s", "hold_s", "band_min_m", "band_rmse_factor",
                        "gain_window_s"})
    d = Windows()
    return Windows(after_s=sec.number("after_s", 0.1, 600.0, default=d.after_s, lo_open=True),
                   before_s=sec.number("before_s", 0.1, 600.0, default=d.before_s),
                   hold_s=sec.number("hold_s", 0.01, 60.0, default=d.hold_s),
                   band_min_m=sec.number("band_min_m", 0.0, 10.0, default=d.band_min_m),
                   band_rmse_factor=sec.number("band_rmse_factor", 0.0, 100.0,
                                               default=d.band_rmse_factor),
                   gain_window_s=sec.number("gain_window_s", 0.1, 60.0, default=d.gain_window_s))


def resolve_mission(mission: str, here: Path) -> Path:
    """A mission of the campaign file: a path relative to the file's folder, else what `fly`
    takes (a path from the current folder or a bundled mission's name)."""
    beside = here / mission
    if beside.is_file():
        return beside
    return mission_path(mission)


def load_campaign(path: str | Path, check_missions: bool = True) -> Campaign:
    """Read and validate a campaign file; check_missions: every mission must resolve now (not
    needed to report on logs already flown)."""
    path = Path(path)
    root = Section(read_yaml(path), path, "")
    root.reject_unknown({"runs", "controllers", "targets", "output", "windows"})
    runs = root.number("runs", 1, 1000, default=1)
    if not math.isclose(runs, round(runs)):
        raise ConfigError(str(path), "runs", f"= {runs:g} must be a whole number of flights")
    targets_raw = root.data.get("targets")
    if not isinstance(targets_raw, list) or not targets_raw:
        raise ConfigError(str(path), "targets", "must be a list of at least one target "
                                                "(name, autopilot, missions, ...)")
    here = path.parent
    targets = tuple(_target(Section(t, path, f"targets[{k}]"), check_missions, here)
                    for k, t in enumerate(targets_raw))
    names = [t.name for t in targets]
    if len(set(names)) != len(names):
        raise ConfigError(str(path), "targets", f"two targets share a name: {names}")
    output = root.text("output", "out/campaign")
    return Campaign(source=str(path), runs=int(round(runs)),
                    controllers=_strings(root, "controllers", allowed=CONTROLLERS, min_len=1),
                    targets=targets, output=Path(output),
                    windows=_windows(root.section("windows")) if root.has("windows")
                    else Windows())
