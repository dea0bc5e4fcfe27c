"""`--target-system` / `--target-component` of fly and inspect: which vehicle to talk to when
several share one link (as MAVProxy's ``--target-system``); the link backends pass every other
autopilot over (link/pymavlink_backend.py, link/mavsdk_backend.py)."""

from __future__ import annotations

import argparse

from asmc_offboard.cli.paths import UsageError


def add_target_args(p: argparse.ArgumentParser) -> None:
    """--target-system / --target-component (fly and inspect): which vehicle on a shared link."""
    p.add_argument("--target-system", "--sysid", type=int, default=None, metavar="ID",
                   dest="target_system",
                   help="fly the autopilot with this MAVLink system id (1-255) and ignore "
                        "other vehicles on the link (default: the first autopilot heard)")
    p.add_argument("--target-component", "--compid", type=int, default=None, metavar="ID",
                   dest="target_component",
                   help="the autopilot's component id (1-255; default 1, MAV_COMP_ID_AUTOPILOT1)")


def check_target_args(args: argparse.Namespace) -> None:
    """UsageError naming the flag and the range for an id MAVLink cannot carry (0 is broadcast)."""
    for flag, value in (("--target-system", args.target_system),
                        ("--target-component", args.target_component)):
        if value is not None and not 1 <= value <= 255:
            raise UsageError(f"{flag} {value}: a MAVLink id is 1 to 255 (0 is broadcast)")


def target_options(args: argparse.Namespace) -> dict[str, int]:
    """The Link.connect options for --target-system / --target-component (none when unset)."""
    return {k: v for k, v in (("target_system", args.target_system),
                              ("target_component", args.target_component)) if v is not None}
