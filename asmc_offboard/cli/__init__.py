"""The `asmc-offboard` command line: one sub-command per module in this package.

Each sub-command module exposes `register(subparsers)`, which adds its parser and sets
`func(args) -> int` as the handler. The table below is explicit on purpose (docs/architecture.md).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from asmc_offboard import __version__
from asmc_offboard.errors import AsmcError

# sub-command name -> module under asmc_offboard.cli
SUBCOMMANDS: dict[str, str] = {
    "simulate": "asmc_offboard.cli.simulate_cmd",
    "fly": "asmc_offboard.cli.fly_cmd",
    "check": "asmc_offboard.cli.check_cmd",
    "report": "asmc_offboard.cli.report_cmd",
    "sweep": "asmc_offboard.cli.sweep_cmd",
    "tune": "asmc_offboard.cli.tune_cmd",
    "signing": "asmc_offboard.cli.signing_cmd",
    "configs": "asmc_offboard.cli.configs_cmd",
    "inspect": "asmc_offboard.cli.inspect_cmd",
    "campaign": "asmc_offboard.cli.campaign_cmd",
}

# the sub-commands that run numba kernels here or in the mock they start (first run: ~1 min)
COMPILING = frozenset({"simulate", "fly", "sweep", "tune", "inspect", "campaign"})


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser with every sub-command, or with only the sub-command `only`: a command imports
    just its own module, so `fly` does not load the analysis side (figures, tuning)."""
    parser = argparse.ArgumentParser(
        prog="asmc-offboard",
        description="Integral adaptive sliding-mode control for quadcopters: simulate, fly, analyse.",
    )
    parser.add_argument("--version", action="version", version=f"asmc-offboard {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, module_name in SUBCOMMANDS.items():
        if only is None or name == only:
            importlib.import_module(module_name).register(sub)
    return parser


def _command(argv: list[str]) -> str | None:
    """The sub-command named in argv (its first non-option word), if it is one."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in SUBCOMMANDS else None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command(argv))
    args = parser.parse_args(argv)
    if args.command in COMPILING:
        from asmc_offboard.warmup import first_run_notice

        first_run_notice()
    try:
        return int(args.func(args) or 0)
    except AsmcError as exc:
        print(f"asmc-offboard: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("asmc-offboard: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
