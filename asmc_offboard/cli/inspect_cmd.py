"""`asmc-offboard inspect`: connect, show what the vehicle is and whether `fly` can fly it.

Read only: it never arms, never changes a mode or a parameter. It reads parameters, asks for
AUTOPILOT_VERSION and the estimator status (MAV_CMD_REQUEST_MESSAGE) and, unless ``--passive``,
asks for position + attitude at the rate `fly` asks for (SET_MESSAGE_INTERVAL, volatile) to
measure what arrives. Without ``--connect`` it inspects the bundled mock vehicle.

PX4 SITL: ``--connect udpin:127.0.0.1:14540``; ArduPilot SITL: ``--connect tcp:127.0.0.1:5760``.
Exit codes: 0 ready for `fly`, 3 something `fly` would refuse or fly wrong on (a ``fix`` line),
2 no vehicle / bad input.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import textwrap
from dataclasses import asdict
from enum import Enum
from pathlib import Path

from asmc_offboard.cli.targets import add_target_args, check_target_args, target_options
from asmc_offboard.config.bundled import DEFAULT_OFFBOARD
from asmc_offboard.flight.inspect import Inspection, observe, read_tlog, summarise
from asmc_offboard.flight.types import CommandLevel
from asmc_offboard.link.modes import AutopilotKind

WIDTH = 80
NAMES = {"px4": "PX4", "ardupilot": "ArduPilot"}
EXIT_READY, EXIT_NOT_READY = 0, 3


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inspect", help="connect and show the vehicle's state and offboard "
                                       "parameters (never arms)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", metavar="URL", default=None,
                   help="autopilot connection URL; omitted: start the bundled mock vehicle")
    p.add_argument("--autopilot", choices=[k.value for k in AutopilotKind], default=None,
                   help="expected autopilot; the mock's personality when no --connect (px4)")
    add_target_args(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--passive", action="store_true",
                   help="do not ask for a telemetry rate: measure only what arrives unasked")
    p.add_argument("--level", choices=[c.value for c in CommandLevel], default="attitude",
                   help="the fly level whose telemetry rate is asked for (default attitude)")
    p.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="MAVLink 2 signing key, as for fly")
    p.add_argument("--connect-timeout", type=float, default=None,
                   help="seconds to wait for the HEARTBEAT (default: offboard.yaml "
                        "connect_timeout_s; mock_connect_timeout_s for the mock)")
    p.add_argument("--tlog", type=Path, default=None, metavar="FILE",
                   help="keep the recorded MAVLink stream here (default: a temporary file)")
    p.set_defaults(func=run)


async def _inspect(args: argparse.Namespace, tlog: Path) -> Inspection:
    # fly's helpers: the same mock, the same connect, the same signing checks
    from asmc_offboard.cli.fly_cmd import (
        connect_with_retry,
        load_signing,
        start_mock,
    )
    from asmc_offboard.flight.settings import load_offboard
    from asmc_offboard.flight.status import Console

    offboard = load_offboard(DEFAULT_OFFBOARD)
    rate_hz = offboard.telemetry_rate_hz(CommandLevel(args.level))
    expected = AutopilotKind.parse(args.autopilot) if args.autopilot else None
    signing = load_signing(args.signing_key)
    mock, url = None, args.connect
    if url is None:
        extra = ["--signing-key", str(args.signing_key)] if args.signing_key else []
        if args.target_system is not None:  # the bundled mock is the vehicle asked for
            extra += ["--sysid", str(args.target_system)]
        mock = start_mock(expected or AutopilotKind.PX4, 1.0, None, extra)
        url = mock.url
        print(f"started the bundled mock vehicle (pid {mock.proc.pid}) at {url}", file=sys.stderr)
    try:
        timeout = args.connect_timeout or (offboard.mock_connect_timeout_s if mock is not None
                                           else offboard.connect_timeout_s)
        console = Console()
        link = await connect_with_retry(url, timeout, expected, str(tlog), signing,
                                        console=console, **target_options(args))
        try:
            console.say(f"connected: {link.autopilot.value}, system {link.target_system} "
                        f"component {link.target_component}; reading (a few seconds) ...")
            obs = await observe(link, rate_hz, args.passive)
        finally:
            await link.close()
    finally:
        if mock is not None:
            mock.stop()
    return summarise(obs, list(read_tlog(tlog)))


def _line(label: str, text: str) -> list[str]:
    return textwrap.wrap(text, WIDTH, initial_indent=f"{label:<13}",
                         subsequent_indent=" " * 13) or [label]


def format_text(ins: Inspection) -> list[str]:
    """The report, every line at most 80 columns."""
    hover = f"{ins.hover_thrust:.3f}" if ins.hover_thrust is not None else "not answered"
    out = _line("inspect", f"{ins.url} (read only: nothing armed, no mode or parameter set)")
    out += _line("autopilot", f"{NAMES[ins.autopilot]} {ins.version}, system {ins.system} "
                              f"component {ins.component}")
    out += _line("state", f"mode {ins.mode}, {'ARMED' if ins.armed else 'disarmed'}, "
                          f"landed state {ins.landed_state}")
    out += _line("estimator", f"[{ins.estimator.value}] {ins.estimator_note}")
    out += _line("hover thrust", f"{ins.hover_param} = {hover}")
    out += _line("telemetry", f"[{ins.telemetry.value}] {ins.telemetry_note}")
    out += _line("signing", f"[{ins.signing.value}] {ins.signing_note}")
    out.append(f"{'parameter':<17}{'value':>8}  {'verdict':<7} meaning")
    for p in ins.params:
        value = "-" if p.value is None else f"{p.value:g}"
        head = f"{p.name:<17}{value:>8}  {p.verdict.value:<7} "
        out += textwrap.wrap(p.note, WIDTH, initial_indent=head,
                             subsequent_indent=" " * len(head))
    counts = {v: ins.verdicts().count(v) for v in set(ins.verdicts())}
    tally = ", ".join(f"{n} {v.value}" for v, n in sorted(counts.items(), key=lambda x: x[0].value))
    verdict = "ready for fly" if ins.ready else "NOT ready for fly (see the fix lines)"
    out += _line("result", f"{verdict}; {tally}")
    return out


def _plain(obj: object) -> object:
    if isinstance(obj, Enum):
        return obj.value
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    return obj


def run(args: argparse.Namespace) -> int:
    check_target_args(args)
    with tempfile.TemporaryDirectory(prefix="asmc-inspect-") as tmp:
        tlog = args.tlog or Path(tmp) / "inspect.tlog"
        ins = asyncio.run(_inspect(args, tlog))
    if args.json:
        print(json.dumps({**_plain(asdict(ins)), "ready": ins.ready}, indent=1))
    else:
        print("\n".join(format_text(ins)))
    return EXIT_READY if ins.ready else EXIT_NOT_READY
