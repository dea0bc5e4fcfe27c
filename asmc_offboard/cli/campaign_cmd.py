"""`asmc-offboard campaign FILE`: fly every (target, mission, controller, run) of a campaign file,
one flight at a time (each an ``asmc-offboard fly`` in its own process, with its own log folder),
then write results.json, results.md and one compare figure per (target, disturbance).

Resumable: a flight already flown (its folder holds a finished meta.json) is not flown again
unless --force. ``--report-only`` flies nothing and writes the results from the logs there are.
A target with a ``launch`` gets a fresh autopilot per flight (or one per target), stopped after it
and on Ctrl-C, which first lands the flight in progress. File format and metric definitions:
docs/campaign.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import signal
import sys
import time
from pathlib import Path

from asmc_offboard.campaign import results as R
from asmc_offboard.campaign.config import load_campaign
from asmc_offboard.campaign.runner import fly_campaign, plan
from asmc_offboard.cli.paths import output_dir
from asmc_offboard.cli.report_cmd import compare_flights, write_compare
from asmc_offboard.errors import AsmcError

RESULTS_JSON = "results.json"
RESULTS_MD = "results.md"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("campaign", help="fly a disturbance campaign and tabulate it per controller",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", type=Path, help="campaign YAML file (docs/campaign.md)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: the file's 'output', out/campaign)")
    p.add_argument("--force", action="store_true", help="fly again flights already flown")
    p.add_argument("--report-only", action="store_true",
                   help="fly nothing: the results from the logs already in the output folder")
    p.add_argument("--no-plots", action="store_true", help="no compare figures")
    p.set_defaults(func=run)


def _clean(value):
    """NaN and ±inf as null: results.json is strict JSON (a not-recovered time is null)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def write_results(campaign, out: Path, no_plots: bool) -> dict:
    specs = plan(campaign, out)
    flights = R.collect(specs, campaign.windows)
    rows = R.summarise(flights, campaign.controllers)
    figures = []
    for target in campaign.targets:
        for mission in target.missions:
            key = Path(mission).stem
            mine = [s.folder for s, f in zip(specs, flights, strict=True)
                    if s.target is target and s.mission == mission and f["rows"] >= 2]
            if not mine:
                continue
            folder = out / target.name / key
            try:
                doc = write_compare(compare_flights(mine), folder, no_plots,
                                    f"{target.name}: '{key}', {len(mine)} flights")
            except AsmcError as exc:
                _say(f"compare figure of {target.name} / {key}: skipped ({exc})")
                continue
            if doc.get("figure"):
                figures.append(doc["figure"])
    doc = {"campaign": campaign.source, "generated_unix_s": time.time(), "runs": campaign.runs,
           "controllers": list(campaign.controllers),
           "targets": [t.name for t in campaign.targets],
           "windows": dataclasses.asdict(campaign.windows), "flights": flights, "summary": rows,
           "figures": figures}
    (out / RESULTS_JSON).write_text(json.dumps(_clean(doc), indent=2) + "\n")
    (out / RESULTS_MD).write_text(R.markdown(campaign.source, flights, rows, campaign.controllers))
    return doc


def _terminate(signum, frame):  # noqa: ARG001 - the signal handler's signature
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    campaign = load_campaign(args.file, check_missions=not args.report_only)
    out = output_dir(args.out or campaign.output, "--out")
    out.mkdir(parents=True, exist_ok=True)
    interrupted = False
    if not args.report_only:
        previous = signal.signal(signal.SIGTERM, _terminate)   # a kill lands like Ctrl-C
        # Ctrl-C (SIGINT) as KeyboardInterrupt even if it was ignored when we started (a
        # background job of a non-interactive shell: Python then installs no handler, and a
        # SIGINT sent to the campaign did nothing while both flights were flown); fly does the same
        previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
        try:
            counts = fly_campaign(campaign, out, force=args.force, say=_say)
            _say(f"flown {counts['flown']}, already flown {counts['skipped']}")
        except KeyboardInterrupt:
            interrupted = True
            _say("campaign interrupted: the results below are of the flights flown so far")
        finally:
            signal.signal(signal.SIGTERM, previous)
            signal.signal(signal.SIGINT, previous_int)
    doc = write_results(campaign, out, args.no_plots)
    done = sum(1 for f in doc["flights"] if f["exit_reason"] == R.FINISHED)
    print(f"{len(doc['flights'])} flights, {done} finished; wrote {out / RESULTS_JSON}, "
          f"{out / RESULTS_MD}" + (f" and {len(doc['figures'])} compare figures"
                                   if doc["figures"] else ""))
    return 130 if interrupted else 0
