"""`asmc-offboard configs`: the default configs and missions that ship with the package.

``asmc-offboard configs export DIR`` copies them into DIR (missions under DIR/missions/) to edit;
pass the copies back with ``--config``, ``--vehicle``, ``--offboard-config`` or as the mission.
It refuses to overwrite files already there unless ``--force``. ``asmc-offboard configs list``
prints where the bundled files are.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from asmc_offboard.config.bundled import bundled_missions, config_dir, export_defaults


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("configs", help="list or export the bundled default configs and missions",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = p.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True
    exp = actions.add_parser("export", help="copy the default configs and missions into DIR")
    exp.add_argument("dir", type=Path, metavar="DIR")
    exp.add_argument("--force", action="store_true", help="overwrite files already in DIR")
    exp.set_defaults(func=run_export)
    lst = actions.add_parser("list", help="print the bundled configs and missions")
    lst.set_defaults(func=run_list)


def run_export(args: argparse.Namespace) -> int:
    written = export_defaults(args.dir, force=args.force)
    print(f"wrote {len(written)} files to {args.dir}")
    for path in written:
        print(f"  {path}")
    return 0


def run_list(args: argparse.Namespace) -> int:
    root = config_dir()
    print(f"configs: {root}")
    for path in sorted(root.glob("*.yaml")):
        print(f"  {path.name}")
    print("missions (fly NAME):")
    for name, path in bundled_missions().items():
        print(f"  {name:16s} {path}")
    return 0
