"""`asmc-offboard fly MISSION`: fly a mission file on a real autopilot or the bundled mock.

With ``--connect URL`` it flies whatever is at URL (PX4 SITL: ``udpin:127.0.0.1:14540``;
ArduPilot SITL: ``tcp:127.0.0.1:5760``; serial: ``/dev/ttyACM0,921600``). Without it, it starts the
bundled mock vehicle (``sitl-mock``) in its own process on a free loopback port and flies that.
Ctrl-C lands. Exit codes: 0 finished, 1 error after arming (landed), 2 refused before flying
(bad config, mission or key; arming refused, an unsigned link to a signing autopilot, a link too
slow; never armed; the vehicle already armed without --take-over-armed), 3 safety breach
(hold), 4 link lost or telemetry stale, 5 taken over (an operator, an RC pilot or an autopilot
failsafe changed the mode, or the vehicle disarmed: nothing is handed back), 6 a mission action
refused with ``on_refused: hold`` (hold), 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import sys
import time
from datetime import datetime
from pathlib import Path

from asmc_offboard.cli.embedded_mock import MockProcess, check_mock_options, start_mock
from asmc_offboard.cli.paths import UsageError, output_dir
from asmc_offboard.cli.targets import add_target_args, check_target_args, target_options
from asmc_offboard.config import load_controller, load_vehicle
from asmc_offboard.config.bundled import (
    DEFAULT_CONTROLLER,
    DEFAULT_OFFBOARD,
    DEFAULT_VEHICLE,
    mission_path,
)
from asmc_offboard.control.asmc import ControllerKind
from asmc_offboard.errors import AsmcError, ConfigError, LinkTimeout, MockExited, SigningRequired
from asmc_offboard.flight.autopilot_pilot import AUTOPILOT_CONTROLLER
from asmc_offboard.flight.log import (
    META_NAME,
    TLOG_NAME,
    position_rmse_m,
    read_flight_log,
    steady_state_mask,
)
from asmc_offboard.flight.mission_flight import fly_mission
from asmc_offboard.flight.settings import load_offboard
from asmc_offboard.flight.status import Console
from asmc_offboard.flight.types import CommandLevel, ExitReason
from asmc_offboard.link.base import Link
from asmc_offboard.link.modes import AutopilotKind
from asmc_offboard.link.plausibility import PlausibilityLimits
from asmc_offboard.link.signing import SigningConfig
from asmc_offboard.link.urls import parse_url
from asmc_offboard.mission import load_mission

EXIT_CODES = {ExitReason.FINISHED: 0, ExitReason.ERROR: 1, ExitReason.SAFETY_BREACH: 3,
              ExitReason.LINK_LOST: 4, ExitReason.STALE_TELEMETRY: 4,
              ExitReason.OPERATOR_TAKEOVER: 5, ExitReason.VEHICLE_DISARMED: 5,
              ExitReason.ACTION_REFUSED: 6, ExitReason.INTERRUPTED: 130}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fly", help="fly a mission (against the bundled mock unless --connect)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mission", help="mission YAML file, or the name of a bundled mission "
                                   "(hover, rising_circle, tour; asmc-offboard configs list)")
    p.add_argument("--connect", metavar="URL", default=None,
                   help="autopilot connection URL; omitted: start the bundled mock vehicle")
    p.add_argument("--autopilot", choices=[k.value for k in AutopilotKind], default=None,
                   help="expected autopilot (checked against its HEARTBEAT); the mock's "
                        "personality when no --connect (default px4)")
    p.add_argument("--level", choices=[c.value for c in CommandLevel], default="attitude",
                   help="attitude: outer ASMC -> quaternion + thrust; rates: outer + inner ASMC "
                        "-> body rates + thrust (default attitude)")
    p.add_argument("--controller", choices=[k.value for k in ControllerKind]
                   + [AUTOPILOT_CONTROLLER], default="asmc",
                   help="asmc: the paper's adaptive SMC; benchmark: its constant-gain sign(s) "
                        "law; pid: the PX4-style cascade; autopilot: the autopilot's own "
                        "position controller, sent the mission's reference as "
                        "SET_POSITION_TARGET_LOCAL_NED (--level does not apply) (default asmc)")
    p.add_argument("--log", type=Path, default=None, metavar="DIR",
                   help="log directory (default logs/<mission>-<time>)")
    p.add_argument("--speedup", type=float, default=1.0,
                   help="embedded mock only: simulated time per wall second (default 1)")
    p.add_argument("--scenario", default=None,
                   help="embedded mock only: payload/disturbance profile (e.g. C)")
    p.add_argument("--mock-arg", action="append", default=[], metavar="ARG",
                   help="embedded mock only: extra sitl-mock argument (repeatable)")
    add_target_args(p)
    p.add_argument("--take-over-armed", action="store_true",
                   help="fly a vehicle that is already armed (someone flies it): take it over "
                        "where it is, the mission starting from its position (default: refuse)")
    p.add_argument("--set-guid-options", action="store_true",
                   help="ArduPilot: set GUID_OPTIONS bit 3 (thrust is thrust) if it is clear")
    p.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="MAVLink 2 signing key (32 raw bytes, 64 hex characters or a "
                        "passphrase; owner-only permissions): sign everything sent and drop "
                        "what is not correctly signed. Install it first with "
                        "'asmc-offboard signing setup'. pymavlink URLs only")
    p.add_argument("--connect-timeout", type=float, default=None,
                   help="seconds to wait for the vehicle's HEARTBEAT (default: offboard.yaml "
                        "connect_timeout_s, 15; mock_connect_timeout_s, 90, for the embedded "
                        "mock, whose first start may compile its numba kernels)")
    p.add_argument("--offboard-config", type=Path, default=None,
                   help="session settings (default: the bundled offboard.yaml)")
    p.add_argument("--config", type=Path, default=None,
                   help="controller config (default: the bundled controller.yaml)")
    p.add_argument("--vehicle", type=Path, default=None,
                   help="vehicle config, the nominal model (default: the bundled vehicle_os4.yaml)")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.set_defaults(func=run)


def controller_kind(name: str) -> ControllerKind | str:
    """--controller as fly_mission takes it: a ControllerKind, or "autopilot"."""
    return name if name == AUTOPILOT_CONTROLLER else ControllerKind(name)


HEARTBEAT_NOTICE_PERIOD_S = 5.0  # "waiting for heartbeat" at once, then this often


async def _say_waiting(console: Console, url: str, options: dict[str, object]) -> None:
    """'waiting for heartbeat from URL ...' at once, then every HEARTBEAT_NOTICE_PERIOD_S, as
    MAVProxy does (the first run of the mock may take ~1 min to compile its kernels)."""
    who = ""
    if "target_system" in options or "target_component" in options:
        who = (f" (system {options.get('target_system', 'any')}, "
               f"component {options.get('target_component', 1)})")
    t0 = time.monotonic()
    console.line(f"waiting for heartbeat from {url}{who} ...")
    while True:
        await asyncio.sleep(HEARTBEAT_NOTICE_PERIOD_S)
        console.line(f"waiting for heartbeat from {url}{who} ... {time.monotonic() - t0:.0f} s")


# with the embedded mock, one connect attempt lasts at most this long, so that a TCP connect
# retrying in its thread never outlives a mock that died by more than this
MOCK_ATTEMPT_S = 2.0


async def connect_with_retry(url: str, timeout_s: float, autopilot: AutopilotKind | None,
                             tlog_path: str | None, signing: SigningConfig | None = None,
                             mock: MockProcess | None = None, console: Console | None = None,
                             mavsdk_stall_timeout_s: float | None = None,
                             vehicle_clock_rate: float | None = None,
                             **targets: int) -> Link:
    """Link.connect, retried while a TCP server is not listening yet, within timeout_s.

    With `mock` (the embedded mock), every attempt is raced against the mock's process: if it
    exits, MockExited (with its log's last lines) is raised at once. With `console`, says that
    it is waiting, at once and every few seconds. `targets`: target_system / target_component.
    A MAVSDK link gets ``mavsdk_stall_timeout_s`` (offboard.yaml; None: a link that will not
    fly offboard). ``vehicle_clock_rate``: the vehicle's seconds per ours when known (the
    embedded mock's --speedup), for the plausibility gate's clock check; None: measured."""
    options: dict[str, object] = {**targets}
    if vehicle_clock_rate is not None:
        options["plausibility"] = PlausibilityLimits(clock_rate=vehicle_clock_rate)
    if signing is not None:
        options["signing"] = signing
    if mavsdk_stall_timeout_s is not None and _is_mavsdk(url):
        options["stall_timeout_s"] = mavsdk_stall_timeout_s
    notice = (asyncio.ensure_future(_say_waiting(console, url, options))
              if console is not None else None)
    try:
        return await _connect_loop(url, timeout_s, autopilot, tlog_path, mock, options)
    finally:
        if notice is not None:
            notice.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await notice


async def _connect_loop(url: str, timeout_s: float, autopilot: AutopilotKind | None,
                        tlog_path: str | None, mock: MockProcess | None,
                        options: dict[str, object]) -> Link:
    deadline = time.monotonic() + timeout_s
    while True:
        left = deadline - time.monotonic()
        attempt_s = max(left, 0.5) if mock is None else min(max(left, 0.5), MOCK_ATTEMPT_S)
        try:
            connecting = Link.connect(url, timeout_s=attempt_s, autopilot=autopilot,
                                      tlog_path=tlog_path, **options)
            if mock is None:
                return await connecting
            return await mock.race(connecting, "fly was connecting to it")
        except (ValueError, OverflowError) as exc:   # unknown scheme, bad host or port
            raise ConfigError("--connect", url, f"is not a usable connection URL ({exc}); e.g. "
                              "udpin:127.0.0.1:14540, tcp:127.0.0.1:5760, /dev/ttyACM0,921600"
                              ) from None
        except (ConnectionError, OSError, LinkTimeout) as exc:
            if time.monotonic() + 0.2 >= deadline:
                if mock is not None and isinstance(exc, LinkTimeout):
                    raise LinkTimeout(f"the bundled mock vehicle (pid {mock.proc.pid}, still "
                                      f"running) did not answer within {timeout_s:.0f} s: "
                                      f"{exc}") from exc
                raise
            await asyncio.sleep(0.2)


def _is_mavsdk(url: str) -> bool:
    try:
        return parse_url(url).backend == "mavsdk"
    except ValueError:
        return False  # Link.connect names the problem


def load_signing(path: Path | None) -> SigningConfig | None:
    """The --signing-key file as a config; SigningError naming the file if it is unusable."""
    return None if path is None else SigningConfig.from_key_file(path)


def check_signing(link: Link, signing: SigningConfig | None) -> None:
    """Before anything is asked of the vehicle: an unsigned link to a signing autopilot is
    refused (the autopilot would silently drop every command and setpoint)."""
    if signing is None and link.vehicle_signs:
        raise SigningRequired(
            f"the autopilot at {link.url} signs its MAVLink messages (signed HEARTBEAT from "
            f"system {link.target_system}) and ignores unsigned commands and setpoints: pass "
            "--signing-key FILE with the key installed on it (asmc-offboard signing setup)")


async def _fly(args: argparse.Namespace, log_dir: Path) -> int:
    mission = load_mission(mission_path(args.mission))
    level = CommandLevel(args.level)
    # the defaults are resolved here, at the command line, and nowhere below it
    # (the bundled mock starts with GUID_OPTIONS = 0 as ArduPilot does; when fly starts it, the
    # first run should just fly, so fly may set the bit on its own mock)
    offboard = load_offboard(args.offboard_config or DEFAULT_OFFBOARD,
                             set_guid_options=args.set_guid_options or args.connect is None,
                             take_over_armed=args.take_over_armed,
                             **({"status_period_s": 0.0} if args.quiet else {}))
    controller = load_controller(args.config or DEFAULT_CONTROLLER)
    vehicle = load_vehicle(args.vehicle or DEFAULT_VEHICLE)
    expected = AutopilotKind.parse(args.autopilot) if args.autopilot else None
    signing = load_signing(args.signing_key)
    # only now, with the mission and every config valid, is there a flight to log
    log_dir.mkdir(parents=True, exist_ok=True)
    console = Console()
    mock = None
    url = args.connect
    if url is None:
        mock_args = list(args.mock_arg)
        if args.signing_key is not None:  # the bundled mock gets the same key
            mock_args += ["--signing-key", str(args.signing_key)]
        if args.target_system is not None:  # the bundled mock is the vehicle asked for
            mock_args += ["--sysid", str(args.target_system)]
        mock = start_mock(expected or AutopilotKind.PX4, args.speedup, args.scenario,
                          mock_args, log_dir)
        url = mock.url
        print(f"started the bundled mock vehicle (pid {mock.proc.pid}) at {url}, "
              f"speed-up {args.speedup:g}", file=sys.stderr)
    mock_died = False
    try:
        timeout = args.connect_timeout or (offboard.mock_connect_timeout_s if mock is not None
                                           else offboard.connect_timeout_s)
        link = await connect_with_retry(url, timeout, expected, str(log_dir / TLOG_NAME),
                                        signing, mock=mock, console=console,
                                        mavsdk_stall_timeout_s=offboard.mavsdk_stall_timeout_s,
                                        vehicle_clock_rate=None if mock is None else args.speedup,
                                        **target_options(args))
        try:
            check_signing(link, signing)
            console.say(f"connected: {link.autopilot.value}, system {link.target_system} "
                        f"component {link.target_component}, at {url}")
            how = ("as position targets for the autopilot's own controller"
                   if args.controller == AUTOPILOT_CONTROLLER else
                   f"at the {level.value} level with the {args.controller} controller")
            console.say(f"mission '{mission.name}' ({mission.duration_s:.1f} s) {how}")
            result, _ = await fly_mission(link, mission, level, offboard, log_dir,
                                          controller=controller, vehicle=vehicle,
                                          kind=controller_kind(args.controller),
                                          console=console)
        finally:
            await link.close()
    except AsmcError as exc:
        # an error that reaches here came before arming (after it, the session lands and
        # returns a result): if the mock died, that is the cause worth reporting
        if mock is not None and mock.exited() and not isinstance(exc, MockExited):
            exc = MockExited(mock.exit_message(f"fly was getting ready to fly ({exc})"))
            record_refusal(log_dir, url, exc)
            raise exc from None
        record_refusal(log_dir, url, exc)
        raise
    finally:
        if mock is not None:
            mock_died = mock.exited()  # on its own: fly has not stopped it yet
            mock.stop()
    _summary(result, log_dir)
    if mock_died:
        print(f"asmc-offboard: error: {mock.exit_message('fly was flying it')}", file=sys.stderr)
        return EXIT_CODES[result.reason] or EXIT_CODES[ExitReason.ERROR]
    return EXIT_CODES[result.reason]


# meta.json's exit_reason for a flight that never began, by the error that stopped it
REFUSALS: tuple[tuple[type[BaseException], str], ...] = (
    (MockExited, "mock_exited"), (LinkTimeout, "no_heartbeat"), (SigningRequired, "signing"),
    (ConfigError, "refused"), (AsmcError, "refused"))


def record_refusal(log_dir: Path, url: str, exc: BaseException) -> None:
    """A flight that stopped before its log opened (no heartbeat, a dead mock, a bad URL):
    meta.json says why, beside what the folder holds (the tlog, the mock's log). A folder that
    would otherwise be empty gets nothing (and is removed: `_drop_if_empty`)."""
    if (log_dir / META_NAME).exists() or not log_dir.is_dir() or not any(log_dir.iterdir()):
        return
    reason = next(name for kind, name in REFUSALS if isinstance(exc, kind))
    meta = {"exit_reason": reason, "exit_detail": str(exc), "url": url,
            "error": type(exc).__name__, "rows": 0, "started_unix_s": time.time(),
            "files": sorted(p.name for p in log_dir.iterdir())}
    with contextlib.suppress(OSError):
        (log_dir / META_NAME).write_text(json.dumps(meta, indent=2) + "\n")


def _summary(result, log_dir: Path) -> None:
    data, _meta = read_flight_log(log_dir)
    rmse = position_rmse_m(data, steady_state_mask(data)) if len(data["t_boot_s"]) else float("nan")
    print(file=sys.stderr)
    print(f"exit: {result.reason.value}" + (f" ({result.detail})" if result.detail else ""))
    if result.takeover is not None:
        print("handed back in: - (taken over: the vehicle has an owner; no command was sent "
              "after the heartbeat that showed it)")
    else:
        print(f"handed back in: {result.handback_mode.value if result.handback_mode else '-'} "
              f"({'confirmed' if result.handback_ok else 'not confirmed'})")
    print(f"control cycles: {result.cycles}; trajectory steady-state position RMSE: "
          + (f"{rmse:.4f} m" if math.isfinite(rmse) else "none"))  # none: no trajectory
    for note in result.notes:
        print(f"note: {note}")
    print(f"log: {log_dir} (flight.csv, flight.tlog, meta.json)")


def validate_args(args: argparse.Namespace) -> None:
    """Flags that argparse cannot check alone; UsageError naming the flag and what is allowed."""
    check_target_args(args)
    timeout = args.connect_timeout
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise UsageError(f"--connect-timeout {timeout:g}: must be a positive number of seconds "
                         "(default 15; 90 for the embedded mock)")
    if args.connect is not None:
        given = [flag for flag, used in (("--speedup", args.speedup != 1.0),
                                         ("--scenario", args.scenario is not None),
                                         ("--mock-arg", bool(args.mock_arg))) if used]
        if given:
            verb = "applies" if len(given) == 1 else "apply"
            raise UsageError(f"{' and '.join(given)} {verb} to the embedded mock only; with "
                             "--connect the vehicle at the URL flies as it is: drop "
                             f"{' and '.join(given)}, or drop --connect")
        return
    check_mock_options(args.speedup, args.scenario)   # the mock's own limits, one line


def run(args: argparse.Namespace) -> int:
    validate_args(args)
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    log_dir = output_dir(args.log or Path("logs") / f"{Path(args.mission).stem}-{stamp}", "--log")
    # the folders this run would create (the log folder, and logs/ itself on a first run)
    new = [p for p in (log_dir, log_dir.parent) if not p.exists()]
    try:
        return asyncio.run(_fly(args, log_dir))
    finally:
        _drop_if_empty(new)


def _drop_if_empty(folders: list[Path]) -> None:
    """A flight that never opened its link (a bad URL, no vehicle) leaves no empty folder."""
    for folder in folders:
        try:
            folder.rmdir()  # only succeeds when empty
        except OSError:
            pass
