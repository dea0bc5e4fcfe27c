"""The campaign's results from its log folders: results.json (every flight) and results.md (per
target × disturbance, per controller: median and range over runs, and ASMC's ratios).

`collect` reads the folders (flight.csv, meta.json, campaign_flight.json); `summarise` and
`markdown` are pure. Statistics are over the runs that finished; every other flight is counted
beside them with its exit reason, so nothing is dropped silently. Lower is better for every
metric, so a ratio ASMC / other below 1 is ASMC ahead.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np

from asmc_offboard.campaign.runner import FLIGHT_RECORD, FlightSpec
from asmc_offboard.errors import AsmcError
from asmc_offboard.flight.log import (
    META_NAME,
    SEGMENT_KIND_CODES,
    position_rmse_m,
    read_flight_log,
    steady_state_mask,
)
from asmc_offboard.mission import SegmentKind
from asmc_offboard.sim import disturbance_metrics as D

# (key in a flight's event dict, heading, unit, format)
METRICS: tuple[tuple[str, str, str, str], ...] = (
    ("peak_m", "Peak deviation", "m", ".3f"),
    ("rmse_after_m", "RMSE after the event", "m", ".3f"),
    ("recovery_s", "Recovery time", "s", ".2f"),
    ("thrust_tv_per_s", "Thrust total variation per second", "1/s", ".3f"),
    ("thrust_hf_fraction", "Thrust power above 5 Hz", "fraction", ".3f"),
    # every controller's motors (flight.csv motor_out_mean): tables drawn when a log has them
    ("motor_tv_per_s", "Motor outputs' mean, total variation per second", "1/s", ".3f"),
    ("motor_hf_fraction", "Motor outputs' mean, power above 5 Hz", "fraction", ".3f"),
)
OPTIONAL = frozenset({"motor_tv_per_s", "motor_hf_fraction"})
REFERENCE = "asmc"
FINISHED = "finished"


def _flown_rows(data: dict[str, np.ndarray]) -> np.ndarray:
    """Rows of the mission proper: neither the take-off nor the landing."""
    kind = data["segment_kind"]
    return ((kind != SEGMENT_KIND_CODES[SegmentKind.TAKEOFF])
            & (kind != SEGMENT_KIND_CODES[SegmentKind.LAND]))


def _event_row(m: D.EventMetrics) -> dict:
    """The event's metrics, with its thrust and motor chattering flattened for the tables
    (recovery_s None: not recovered, an infinite time in the statistics)."""
    d = m.to_dict()
    d["thrust_tv_per_s"] = m.thrust.tv_per_s if m.thrust else None
    d["thrust_hf_fraction"] = m.thrust.hf_fraction if m.thrust else None
    d["thrust_signal"] = m.thrust.signal if m.thrust else None
    d["motor_tv_per_s"] = m.motors.tv_per_s if m.motors else None
    d["motor_hf_fraction"] = m.motors.hf_fraction if m.motors else None
    return d


def collect_flight(spec: FlightSpec, windows: D.Windows) -> dict:
    """One flight's entry of results.json from its folder (whatever state it is in)."""
    row: dict = {"target": spec.target.name, "autopilot": spec.target.autopilot,
                 "mission": spec.mission_key, "controller": spec.controller, "run": spec.run,
                 "log": str(spec.folder), "exit_code": None, "exit_reason": "not_flown",
                 "exit_detail": "", "rows": 0, "rmse_m": None,
                 "trajectory_steady_state_rmse_m": None, "events": []}
    rec_path = spec.folder / FLIGHT_RECORD
    if rec_path.exists():
        rec = json.loads(rec_path.read_text())
        row["exit_code"] = rec.get("exit_code")
        row["wall_s"] = rec.get("wall_s")
        row["exit_reason"] = "no_log"
        tail = rec.get("output_tail", [])
        errors = [ln for ln in tail if ln.startswith("asmc-offboard: error:")]
        row["exit_detail"] = (errors or tail or [""])[-1]
        if rec.get("timed_out"):
            row["exit_detail"] = "flight_timeout_s reached; " + row["exit_detail"]
    if not (spec.folder / META_NAME).exists():
        return row
    meta = json.loads((spec.folder / META_NAME).read_text())
    row["exit_reason"] = meta.get("exit_reason") or "unfinished"
    if meta.get("exit_detail") or row["exit_reason"] == FINISHED:
        row["exit_detail"] = meta.get("exit_detail") or ""
    row["actions"] = meta.get("actions", [])
    try:
        data, meta = read_flight_log(spec.folder)
    except AsmcError as exc:
        row["exit_detail"] = f"{row['exit_detail']} (log unreadable: {exc})".strip()
        return row
    n = len(data["t_boot_s"])
    row["rows"] = n
    if n >= 2:
        rmse = position_rmse_m(data, _flown_rows(data))   # NaN: it never got past take-off
        row["rmse_m"] = rmse if math.isfinite(rmse) else None
        ss = position_rmse_m(data, steady_state_mask(data))
        row["trajectory_steady_state_rmse_m"] = ss if math.isfinite(ss) else None
        row["events"] = [_event_row(m) for m in D.flight_events(data, meta, windows)]
    return row


def collect(specs: Sequence[FlightSpec], windows: D.Windows) -> list[dict]:
    return [collect_flight(s, windows) for s in specs]


def _stats(values: list[float]) -> dict | None:
    if not values:
        return None
    a = np.array(values, dtype=float)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()),
            "n": len(values)}


def _event_keys(flights: list[dict]) -> list[tuple[int, str]]:
    """(ordinal, '#<action index> <what>') of the events of a (target, mission), from its
    flights (the longest list of events: a flight whose action was refused has fewer)."""
    best: list[dict] = max((f["events"] for f in flights), key=len, default=[])
    return [(k, f"#{e['event'].get('index', k)} {e['event']['what']}")
            for k, e in enumerate(best)]


def summarise(flights: Sequence[dict], controllers: Sequence[str]) -> list[dict]:
    """One row per (target, mission, event) (event None: the whole flight's RMSE), each with,
    per controller, the statistics of every metric over its finished runs and the count and
    exit reasons of the others; plus ASMC's ratio of medians to each other controller."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for f in flights:
        groups.setdefault((f["target"], f["mission"]), []).append(f)
    rows = []
    for (target, mission), group in groups.items():
        keys: list[tuple[int | None, str]] = [(None, "whole flight"), *_event_keys(group)]
        for ordinal, what in keys:
            row = {"target": target, "mission": mission, "event": ordinal, "what": what,
                   "controllers": {}, "ratios": {}}
            for ctrl in controllers:
                mine = [f for f in group if f["controller"] == ctrl]
                ok = [f for f in mine if f["exit_reason"] == FINISHED]
                cell: dict = {"runs": len(mine), "finished": len(ok),
                              "not_finished": sorted(f"run {f['run']}: {f['exit_reason']}"
                                                     for f in mine if f not in ok)}
                if ordinal is None:
                    cell["rmse_m"] = _stats([f["rmse_m"] for f in ok if f["rmse_m"] is not None])
                else:
                    evs = [f["events"][ordinal] for f in ok if len(f["events"]) > ordinal]
                    cell["event_missing"] = len(ok) - len(evs)
                    for key, *_ in METRICS:
                        vals = [math.inf if key == "recovery_s" and e[key] is None
                                else e.get(key) for e in evs]
                        cell[key] = _stats([v for v in vals if v is not None
                                            and not (isinstance(v, float) and math.isnan(v))])
                    cell["not_recovered"] = sum(1 for e in evs if e["recovery_s"] is None)
                row["controllers"][ctrl] = cell
            row["ratios"] = _ratios(row["controllers"], ordinal is None)
            rows.append(row)
    return rows


def _ratios(cells: dict[str, dict], whole: bool) -> dict[str, dict[str, float | None]]:
    if REFERENCE not in cells:
        return {}
    keys = ["rmse_m"] if whole else [k for k, *_ in METRICS]
    out: dict[str, dict[str, float | None]] = {}
    for other, cell in cells.items():
        if other == REFERENCE:
            continue
        out[other] = {}
        for key in keys:
            a, b = cells[REFERENCE].get(key), cell.get(key)
            ratio = None
            if a is not None and b is not None and math.isfinite(a["median"]) \
                    and math.isfinite(b["median"]) and b["median"] > 0:
                ratio = a["median"] / b["median"]
            out[other][key] = ratio
    return out


def _num(v: float, fmt: str) -> str:
    return "not rec." if math.isinf(v) else format(v, fmt)


def _cell(cell: dict, key: str, fmt: str) -> str:
    st = cell.get(key)
    parts = []
    if st is not None:
        same = format(st["min"], fmt) == format(st["max"], fmt)
        parts.append(_num(st["median"], fmt) if st["n"] == 1 or same else
                     f"{_num(st['median'], fmt)} [{_num(st['min'], fmt)}–{_num(st['max'], fmt)}]")
    elif cell["runs"] == 0:
        parts.append("not in the campaign")
    else:
        parts.append("—")
    if cell["finished"] < cell["runs"]:
        parts.append(f"({cell['runs'] - cell['finished']} of {cell['runs']} not finished: "
                     + ", ".join(cell["not_finished"]) + ")")
    if key == "recovery_s" and cell.get("not_recovered"):
        parts.append(f"({cell['not_recovered']} not recovered)")
    if cell.get("event_missing"):
        parts.append(f"({cell['event_missing']} without this event)")
    return " ".join(parts)


def _ratio(v: float | None) -> str:
    return "—" if v is None else f"{v:.2f}"


def _table(rows: list[dict], controllers: Sequence[str], key: str, fmt: str) -> list[str]:
    others = [c for c in controllers if c != REFERENCE] if REFERENCE in controllers else []
    head = ["target", "disturbance", "event", *controllers, *(f"asmc/{c}" for c in others)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        event = r["what"]
        cells = [_cell(r["controllers"][c], key, fmt) for c in controllers]
        ratios = [_ratio(r["ratios"].get(c, {}).get(key)) for c in others]
        lines.append("| " + " | ".join([r["target"], r["mission"], event, *cells, *ratios])
                     + " |")
    return lines


def _flight_line(f: dict) -> str:
    rmse = "—" if f["rmse_m"] is None else f"{f['rmse_m']:.3f}"
    detail = (f["exit_detail"] or "").replace("|", "/").replace("\n", " ")[:90]
    return (f"| {f['target']} | {f['mission']} | {f['controller']} | {f['run']} | "
            f"{f['exit_reason']} | {detail} | {f['rows']} | {rmse} | {len(f['events'])} |")


def markdown(source: str, flights: Sequence[dict], rows: list[dict],
             controllers: Sequence[str]) -> str:
    """results.md: the flights, then one table per metric (median [min–max] over finished runs)."""
    done = sum(1 for f in flights if f["exit_reason"] == FINISHED)
    out = [f"# Campaign results: {source}", "",
           f"{len(flights)} flights: {done} finished, {len(flights) - done} not "
           "(listed below with their exit reasons; statistics are over the finished runs).",
           "Lower is better for every metric: a ratio asmc/X below 1 is the ASMC ahead of X "
           "(ratio of medians). Definitions: docs/campaign.md.", "",
           "## Flights", "",
           "| target | mission | controller | run | exit | detail | rows | RMSE m | events |",
           "|---|---|---|---|---|---|---|---|---|", *[_flight_line(f) for f in flights], "",
           "## Position RMSE over the whole flight [m] (take-off and landing excluded)", "",
           *_table([r for r in rows if r["event"] is None], controllers, "rmse_m", ".3f")]
    events = [r for r in rows if r["event"] is not None]
    if not events:
        out += ["", "No accepted mission action in these flights: no disturbance metrics."]
    for key, heading, unit, fmt in METRICS:
        if key in OPTIONAL and not any(c.get(key) for r in events
                                       for c in r["controllers"].values()):
            continue
        if events:
            out += ["", f"## {heading} [{unit}]", "", *_table(events, controllers, key, fmt)]
    return "\n".join(out) + "\n"
