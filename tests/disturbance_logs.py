"""Synthetic flight logs with mission actions (the meta.json ``actions`` contract,
docs/campaign.md), written with the real flight-log writer, for the report and campaign tests.

A 40 s flight at 50 Hz: takeoff (segment 0, 0-5 s), hold (segment 1, 5-35 s), land (segment 2).
Actions: an accepted SIH_MASS step at 15 s (acknowledged at 15.04 s), a refused one at 20 s and an
accepted restore at 25 s. After each accepted one the position error jumps to `peak_m` and decays
as exp(−t/tau_s) to the hover error `floor_m`; the thrust carries a `chatter` amplitude at 12 Hz
after the first event; Γ̂z steps from 0.5 to `gamma_after`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from asmc_offboard.flight.log import COLUMN_INDEX, COLUMNS, SEGMENT_KIND_CODES, FlightLog
from asmc_offboard.mission import SegmentKind

DT = 0.02
T_END = 40.0
EVENTS_S = (15.04, 25.0)
ACTIONS = [
    {"index": 0, "kind": "set_param", "what": "SIH_MASS=1.3", "due_s": 15.0, "sent_s": 15.01,
     "ack_s": 15.04, "result": "accepted", "detail": ""},
    {"index": 1, "kind": "set_param", "what": "SIH_KDV=9", "due_s": 20.0, "sent_s": 20.0,
     "ack_s": 20.03, "result": "refused", "detail": "MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE"},
    {"index": 2, "kind": "set_param", "what": "SIH_MASS=1.0", "due_s": 25.0, "sent_s": 25.0,
     "ack_s": None, "result": "accepted", "detail": "no PARAM_VALUE echo"},
]


def _segment(t: float) -> tuple[int, SegmentKind]:
    if t < 5.0:
        return 0, SegmentKind.TAKEOFF
    if t < 35.0:
        return 1, SegmentKind.HOLD
    return 2, SegmentKind.LAND


def error_m(t: np.ndarray, peak_m: float, tau_s: float, floor_m: float) -> np.ndarray:
    """The synthetic error norm: floor_m, plus peak_m·exp(−(t − t_k)/tau_s) after each event."""
    e = np.full(t.shape, floor_m)
    for t_k in EVENTS_S:
        after = t >= t_k
        e[after] += (peak_m - floor_m) * np.exp(-(t[after] - t_k) / tau_s)
    return e


def write_flight(folder: Path, controller: str = "asmc", peak_m: float = 0.2, tau_s: float = 0.5,
                 floor_m: float = 0.01, chatter: float = 0.0, gamma_after: float = 2.0,
                 exit_reason: str = "finished", autopilot: str = "px4",
                 mission: str = "payload_step_px4", actions: list | None = None,
                 motors: bool = True) -> Path:
    """Write flight.csv + meta.json in folder; the error is all on x (err_x_m = |e|)."""
    t = np.arange(0.0, T_END, DT)
    e = error_m(t, peak_m, tau_s, floor_m)
    wobble = chatter * np.sin(2 * np.pi * 12.0 * t) * (t >= EVENTS_S[0])
    thrust = 0.45 + 0.05 * (t >= EVENTS_S[0]) * (t < EVENTS_S[1]) + wobble
    adaptive = controller not in ("pid", "autopilot")
    meta = {"mission": mission, "level": "attitude", "autopilot": autopilot,
            "controller": controller, "actions": ACTIONS if actions is None else actions,
            "params_restored": [{"name": "SIH_MASS", "value": 1.0, "result": "accepted"}]}
    log = FlightLog(folder, meta).open()
    for k, tk in enumerate(t):
        row = [math.nan] * len(COLUMNS)
        seg, kind = _segment(tk)
        row[:5] = [50.0 + tk, tk, DT, seg, SEGMENT_KIND_CODES[kind]]
        for a in "xyz":
            ref = 1.0 if a == "z" else 0.0
            err = e[k] if a == "x" else 0.0
            row[COLUMN_INDEX[f"ref_{a}_m"]] = ref
            row[COLUMN_INDEX[f"pos_{a}_m"]] = ref - err
            row[COLUMN_INDEX[f"err_{a}_m"]] = err
            g = (gamma_after if tk >= EVENTS_S[0] else 0.5) if a == "z" else 0.0
            row[COLUMN_INDEX[f"gamma_hat_{a}"]] = g if adaptive else 0.0
            row[COLUMN_INDEX[f"c_hat_{a}"]] = 0.3 if adaptive else 0.0
        if controller != "autopilot":
            row[COLUMN_INDEX["thrust_norm"]] = thrust[k]
            row[COLUMN_INDEX["thrust_n"]] = thrust[k] * 14.0
        if "motor_out_mean" in COLUMN_INDEX:   # the column of the apctl branch, once merged
            row[COLUMN_INDEX["motor_out_mean"]] = thrust[k] if motors else math.nan
        log.write_values(row)
    log.close(exit_reason=exit_reason)
    if motors and "motor_out_mean" not in COLUMN_INDEX:
        _append_column(folder / "flight.csv", "motor_out_mean", thrust)
    return folder


def _append_column(csv: Path, name: str, values: np.ndarray) -> None:
    lines = csv.read_text().splitlines()
    out = [f"{lines[0]},{name}"] + [f"{ln},{v:.9g}" for ln, v in zip(lines[1:], values,
                                                                     strict=True)]
    csv.write_text("\n".join(out) + "\n")
