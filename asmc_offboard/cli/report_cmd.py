"""`asmc-offboard report LOG`: the `simulate` metrics and figures for a flown log directory.

Reads ``flight.csv`` (+ ``meta.json``) written by ``fly``, turns it into the simulator's flight
series (t, state, reference, controls, adaptive gains), computes the metrics of docs/model.md with the same
code as ``simulate`` (``report_data.flight_metrics``) and writes the same figures
(``plots.plot_all``), plus the steady-state RMSE per trajectory segment. A flight whose mission acted on the vehicle
(meta.json ``actions`` the autopilot accepted: a payload step, wind, a motor loss) also gets one
row per event of the disturbance metrics (docs/campaign.md) and ``disturbances.png``.

``report --compare DIR [DIR ...]`` overlays several flights of one mission (e.g. one per
controller): the error around each event, one line per flight, and the events' table side by side.

Notes on what a log can hold: the control time series is u1 (the commanded collective force, N)
and, at the ``rates`` level, the inner loop's torques; at the ``attitude`` level the torques are the
autopilot's own and are not known, so they are reported as 0. Rows are at the telemetry rate.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asmc_offboard.cli.extras import draw
from asmc_offboard.cli.paths import UsageError, output_dir
from asmc_offboard.config import load_controller
from asmc_offboard.config.bundled import DEFAULT_CONTROLLER
from asmc_offboard.errors import AsmcError
from asmc_offboard.flight.log import (
    SEGMENT_KIND_CODES,
    position_rmse_m,
    read_flight_log,
    steady_state_mask,
)
from asmc_offboard.flight.rates import euler_rates_from_body
from asmc_offboard.mission import SegmentKind
from asmc_offboard.sim import disturbance_metrics as D
from asmc_offboard.sim import metrics as M
from asmc_offboard.sim.autopilot_log import find_autopilot_log, read_autopilot_log, tracking_rmse
from asmc_offboard.sim.report_data import flight_metrics


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="metrics and figures of a flight log (like simulate)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, nargs="?", default=None,
                   help="log directory written by `fly` (or its flight.csv)")
    p.add_argument("--compare", type=Path, nargs="+", default=None, metavar="DIR",
                   help="overlay these flights (and LOG if given) of one mission: the error "
                        "around each event, one line per flight, and the events side by side")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default LOG/report; with --compare: report-compare)")
    p.add_argument("--steady-state-from", type=float, default=None, metavar="S",
                   help="mission time where the steady-state window starts (default: 4 s into "
                        "the first trajectory segment, or 10 s)")
    p.add_argument("--autopilot-log", type=Path, default=None, metavar="FILE",
                   help="the autopilot's own log of the flight (PX4 .ulg, ArduPilot .BIN): "
                        "tracking error against its estimator and, in SITL, the simulator's "
                        "truth (default: the one .ulg/.BIN in the log folder, if any)")
    p.add_argument("--json", action="store_true", help="print the metrics as one JSON document")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--config", type=Path, default=None,
                   help="controller config, for the benchmark's C1 (default: the bundled "
                        "controller.yaml)")
    p.set_defaults(func=run)


@dataclass(frozen=True)
class LoggedFlight:
    """A flight log in the shape of simulate.SimResult (the attributes metrics/plots read)."""

    t_s: np.ndarray
    state: np.ndarray  # (n, 12): pos, vel, euler, euler rates
    ref: np.ndarray  # (n, 12): pos, vel, acc, yaw, yaw rate (0), yaw acc (0)
    u: np.ndarray  # (n, 4): u1 [N], torques [N m] (0 at the attitude level)
    u_acc: np.ndarray
    s: np.ndarray  # (n, 6)
    gamma_hat: np.ndarray
    c_hat: np.ndarray
    att_d: np.ndarray  # (n, 3)
    c1: np.ndarray  # (6,)
    dt_s: float
    failed: int = 0


def _cols(data: dict[str, np.ndarray], names: list[str]) -> np.ndarray:
    """The named columns, 0 where a value is NaN or the column is not in the log (the inner
    loop's at the attitude level: flight/log.py level_columns)."""
    n = len(data["t_boot_s"])
    return np.stack([np.nan_to_num(data[c], nan=0.0) if c in data else np.zeros(n)
                     for c in names], axis=1)


def logged_flight(data: dict[str, np.ndarray], c1: np.ndarray) -> LoggedFlight:
    """Convert the log's columns into a LoggedFlight (mission time as t)."""
    n = len(data["t_boot_s"])
    if n < 2:
        raise AsmcError(f"the flight log has {n} control cycles; at least 2 are needed")
    xyz, rpy = ("x", "y", "z"), ("roll", "pitch", "yaw")
    euler = _cols(data, [f"{a}_rad" for a in rpy])
    body = _cols(data, [f"rate_{a}_rad_s" for a in rpy])
    euler_rates = np.array([euler_rates_from_body(e, w) for e, w in zip(euler, body)])
    state = np.hstack([_cols(data, [f"pos_{a}_m" for a in xyz]),
                       _cols(data, [f"vel_{a}_m_s" for a in xyz]), euler, euler_rates])
    ref = np.hstack([_cols(data, [f"ref_{a}_m" for a in xyz]),
                     _cols(data, [f"ref_v{a}_m_s" for a in xyz]),
                     _cols(data, [f"ref_a{a}_m_s2" for a in xyz]),
                     _cols(data, ["ref_yaw_rad"]), np.zeros((n, 2))])
    u = np.hstack([_cols(data, ["thrust_n"]), _cols(data, [f"torque_{a}_n_m" for a in rpy])])
    return LoggedFlight(
        t_s=data["t_mission_s"], state=state, ref=ref, u=u,
        u_acc=_cols(data, [f"acc_cmd_{a}_m_s2" for a in xyz]),
        s=_cols(data, [f"s_{a}" for a in xyz + rpy]),
        gamma_hat=_cols(data, [f"gamma_hat_{a}" for a in xyz + rpy]),
        c_hat=_cols(data, [f"c_hat_{a}" for a in xyz + rpy]),
        att_d=_cols(data, [f"{a}_cmd_rad" for a in rpy]), c1=c1,
        dt_s=float(np.median(data["dt_s"])))


def default_steady_start(data: dict[str, np.ndarray]) -> float:
    traj = data["segment_kind"] == SEGMENT_KIND_CODES[SegmentKind.TRAJECTORY]
    return float(data["t_mission_s"][traj][0] + 4.0) if traj.any() else 10.0


def segment_table(data: dict[str, np.ndarray]) -> list[dict]:
    """Per mission segment: kind, duration, RMSE over the whole segment, max |e|."""
    rows = []
    kinds = {v: k.value for k, v in SEGMENT_KIND_CODES.items()}
    for index in np.unique(data["segment"]):
        m = data["segment"] == index
        e = np.sqrt(data["err_x_m"][m] ** 2 + data["err_y_m"][m] ** 2 + data["err_z_m"][m] ** 2)
        t = data["t_mission_s"][m]
        rows.append({"segment": int(index), "kind": kinds[int(data["segment_kind"][m][0])],
                     "duration_s": float(t[-1] - t[0]), "rmse_m": position_rmse_m(data, m),
                     "max_err_m": float(e.max())})
    return rows


def autopilot_lines(ap: dict) -> list[str]:
    """Tracking RMSE against our telemetry, the autopilot's estimate and the truth, in 80 columns."""
    def row(label: str, value: float, source: str | None, rows: int) -> str:
        # 80 columns with PX4's longest source: vehicle_local_position_groundtruth, 1200 rows
        if source is None:
            return f"  {label:<21} {'-':>7}    (not in this log)"
        return f"  {label:<21} {value:7.4f} m  {source}, {rows} rows"
    out = [f"tracking RMSE, trajectory steady state, {ap['rows']} rows of flight.csv:",
           f"  {'against':<21} {'RMSE':>7}    source",
           f"  {'our telemetry':<21} {ap['telemetry_m']:7.4f} m  flight.csv",
           row("the estimator", ap["estimate_m"], ap["estimate_source"], ap["estimate_rows"]),
           row("the simulator's truth", ap["truth_m"], ap["truth_source"], ap["truth_rows"])]
    if "truth_origin_offset_m" in ap:
        out.append(f"  (truth origin moved {ap['truth_origin_offset_m']:.3f} m onto the "
                   f"estimator's; estimate vs truth {ap['estimate_vs_truth_m']:.4f} m)")
        out.append(f"  (origins from {ap['truth_origin_from']})" if ap.get("truth_origin_from")
                   else "  (origins not in the log: the median offset before the flight)")
    return out


def run(args: argparse.Namespace) -> int:
    if args.compare is not None:
        return run_compare(args)
    if args.log is None:
        raise UsageError("report: give a LOG folder written by fly, or --compare DIR [DIR ...]")
    data, meta = read_flight_log(args.log)
    ctrl = load_controller(args.config or DEFAULT_CONTROLLER)  # resolved here, at the CLI
    c1 = np.array([ctrl.asmc.channel(c).c1 for c in ("x", "y", "z", "roll", "pitch", "yaw")])
    flight = logged_flight(data, c1)
    ss_from = args.steady_state_from if args.steady_state_from is not None \
        else default_steady_start(data)
    # meta.json's controller (logs from before it existed were the ASMC's); the autopilot's
    # own controller flies position targets, at no command level of ours
    name = meta.get("controller", "asmc")
    label = name if name == "autopilot" else f"{name} ({meta.get('level', '?')})"
    metrics = flight_metrics(flight, ss_from)
    segs = segment_table(data)
    traj_rmse = position_rmse_m(data, steady_state_mask(data))
    log_dir = args.log if args.log.is_dir() else args.log.parent
    out = output_dir(args.out or log_dir / "report", "--out")
    out.mkdir(parents=True, exist_ok=True)
    doc = {"log": str(log_dir), "meta": meta, "steady_state_from_s": ss_from,
           "trajectory_steady_state_rmse_m": traj_rmse, "segments": segs,
           "controllers": {label: metrics.to_dict()}}
    ap_path = args.autopilot_log or find_autopilot_log(log_dir)
    if ap_path is not None:
        ap_log = read_autopilot_log(ap_path)
        doc["autopilot_log"] = {"path": str(ap_path), "kind": ap_log.kind,
                                **tracking_rmse(data, steady_state_mask(data), ap_log)}
    events = D.flight_events(data, meta)
    if events:
        doc["disturbances"] = [m.to_dict() for m in events]
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, default=str))
    figures = draw(args.no_plots, "asmc_offboard.sim.plots", "plot_all", {label: flight}, out,
                   f"Flight '{meta.get('mission', '?')}':")
    if events:
        fig = draw(args.no_plots, "asmc_offboard.sim.disturbance_plots", "plot_disturbances",
                   D.series_from_log(data, meta.get("controller")), events,
                   out / DISTURBANCES_PNG, f"'{meta.get('mission', '?')}', "
                   f"{meta.get('controller', '?')} on {meta.get('autopilot', '?')}")
        figures = [*figures, fig] if fig else figures
    if args.json:
        print(json.dumps(doc, default=str))
        return 0
    print(f"flight '{meta.get('mission', '?')}' on {meta.get('autopilot', '?')} at the "
          f"{meta.get('level', '?')} level: {len(flight.t_s)} cycles, exit "
          f"{meta.get('exit_reason', '?')}, median dt {flight.dt_s * 1e3:.1f} ms, "
          f"steady state t >= {ss_from:g} s")
    print(M.table({label: metrics}))
    print(f"{'seg':>3} {'kind':<10} {'dur s':>7} {'RMSE m':>8} {'max|e| m':>9}")
    for r in segs:
        print(f"{r['segment']:>3} {r['kind']:<10} {r['duration_s']:7.2f} {r['rmse_m']:8.4f} "
              f"{r['max_err_m']:9.4f}")
    print(f"trajectory steady-state position RMSE: {traj_rmse:.4f} m" if np.isfinite(traj_rmse)
          else "trajectory steady-state position RMSE: none, this mission has no trajectory "
               "segment (the per-segment RMSE is above)")
    if "autopilot_log" in doc:
        print("\n".join(autopilot_lines(doc["autopilot_log"])))
    if events:
        print(f"disturbances: {len(events)} accepted mission actions")
        print(D.table(events))
    print(f"wrote {out / 'metrics.json'}" + (f" and {len(figures)} figures" if figures else ""))
    return 0


DISTURBANCES_PNG = "disturbances.png"
COMPARE_PNG = "compare.png"


def flight_label(meta: dict, folder: Path, taken: set[str]) -> str:
    """A flight's label in a comparison: its controller, the folder name added when two share one."""
    label = str(meta.get("controller", "?"))
    if label in taken:
        label = f"{label} ({folder.name})"
    taken.add(label)
    return label


def compare_flights(folders: list[Path]) -> dict[str, dict]:
    """label -> {folder, meta, series, events} of each flight log folder (its metrics computed)."""
    out: dict[str, dict] = {}
    taken: set[str] = set()
    for folder in folders:
        data, meta = read_flight_log(folder)
        if len(data["t_boot_s"]) < 2:
            raise AsmcError(f"{folder}: the flight log has {len(data['t_boot_s'])} control "
                            "cycles; nothing to compare")
        label = flight_label(meta, folder if folder.is_dir() else folder.parent, taken)
        out[label] = {"folder": folder, "meta": meta,
                      "series": D.series_from_log(data, meta.get("controller")),
                      "events": D.flight_events(data, meta),
                      "rmse_m": position_rmse_m(data)}
    return out


def compare_table(flights: dict[str, dict]) -> str:
    """The events of several flights side by side: per event, one line per flight."""
    n = max((len(f["events"]) for f in flights.values()), default=0)
    head = (f"{'event':<26} {'flight':<22} {'peak m':>7} {'RMSE> m':>8} {'recov s':>8} "
            f"{'TV/s':>7} {'HF>5Hz':>7}")
    lines = [head, "-" * len(head)]
    if n == 0:
        lines += [f"{'(no mission actions)':<26} {label[:22]:<22} whole-flight RMSE "
                  f"{f['rmse_m']:.4f} m" for label, f in flights.items()]
    for k in range(n):
        for label, f in flights.items():
            if k >= len(f["events"]):
                lines.append(f"{'#' + str(k):<26} {label[:22]:<22} (no such event in this flight)")
                continue
            m = f["events"][k]
            rec = "no" if m.recovery_s is None else f"{m.recovery_s:.2f}"
            th = m.thrust
            lines.append(f"{('#' + str(m.event.index) + ' ' + m.event.what)[:26]:<26} "
                         f"{label[:22]:<22} "
                         f"{m.peak_m:7.3f} {m.rmse_after_m:8.3f} {rec:>8} "
                         f"{(f'{th.tv_per_s:7.3f}' if th else '-'):>7} "
                         f"{(f'{th.hf_fraction:7.3f}' if th else '-'):>7}")
    return "\n".join(lines)


def write_compare(flights: dict[str, dict], out: Path, skip_plots: bool, title: str) -> dict:
    """compare.json and (unless skip_plots) compare.png of flights (compare_flights) in out."""
    out.mkdir(parents=True, exist_ok=True)
    doc = {"flights": {label: {"log": str(f["folder"]), "controller": f["meta"].get("controller"),
                               "mission": f["meta"].get("mission"),
                               "autopilot": f["meta"].get("autopilot"),
                               "exit_reason": f["meta"].get("exit_reason"),
                               "rmse_m": f["rmse_m"],
                               "disturbances": [m.to_dict() for m in f["events"]]}
                       for label, f in flights.items()}}
    (out / "compare.json").write_text(json.dumps(doc, indent=2, default=str))
    figures = draw(skip_plots, "asmc_offboard.sim.disturbance_plots", "plot_compare",
                   {label: (f["series"], f["events"]) for label, f in flights.items()},
                   out / COMPARE_PNG, title)
    doc["figure"] = str(figures) if figures else None
    return doc


def run_compare(args: argparse.Namespace) -> int:
    folders = ([args.log] if args.log is not None else []) + list(args.compare)
    if len(folders) < 2:
        raise UsageError("report --compare: give at least two flights (LOG --compare DIR, or "
                         "--compare DIR DIR ...)")
    flights = compare_flights(folders)
    missions = sorted({str(f["meta"].get("mission", "?")) for f in flights.values()})
    out = output_dir(args.out or Path("report-compare"), "--out")
    doc = write_compare(flights, out, args.no_plots, f"mission '{', '.join(missions)}'")
    if args.json:
        print(json.dumps(doc, default=str))
        return 0
    if len(missions) > 1:
        print(f"note: these flights flew different missions ({', '.join(missions)}): the k-th "
              "event of each is compared")
    print(f"{len(flights)} flights of '{', '.join(missions)}': "
          + ", ".join(f"{label} ({f['meta'].get('exit_reason', '?')})"
                      for label, f in flights.items()))
    print(compare_table(flights))
    print(f"wrote {out / 'compare.json'}" + ("" if args.no_plots else f" and {out / COMPARE_PNG}"))
    return 0
