"""Per-control-cycle flight log: a CSV file with one header line, plus a JSON sidecar.

A log directory holds
  - ``flight.csv``: one row per control cycle, columns ``COLUMNS`` (SI units, ENU world / FLU body,
    angles in rad). CSV with a header was chosen over ``.npz`` because rows reach the disk while
    flying: a controller that is killed still leaves every row up to its last flush (<= 0.25 s).
  - ``meta.json``: mission, autopilot, command level, hover thrust, exit reason, row count.
  - ``flight.tlog``: the raw MAVLink stream, written by the link layer (MAVExplorer / QGC open it).

``read_flight_log(dir)`` loads the CSV back into a dict of numpy arrays (for ``report``).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np

from asmc_offboard.errors import AsmcError
from asmc_offboard.mission import SegmentKind

CSV_NAME = "flight.csv"
META_NAME = "meta.json"
TLOG_NAME = "flight.tlog"

_XYZ = ("x", "y", "z")
_RPY = ("roll", "pitch", "yaw")

COLUMNS: tuple[str, ...] = (
    ("t_boot_s", "t_mission_s", "dt_s", "segment", "phase")
    + tuple(f"ref_{a}_m" for a in _XYZ)
    + tuple(f"ref_v{a}_m_s" for a in _XYZ)
    + tuple(f"ref_a{a}_m_s2" for a in _XYZ)
    + ("ref_yaw_rad",)
    + tuple(f"pos_{a}_m" for a in _XYZ)
    + tuple(f"vel_{a}_m_s" for a in _XYZ)
    + tuple(f"{a}_rad" for a in _RPY)
    + tuple(f"rate_{a}_rad_s" for a in _RPY)
    + tuple(f"err_{a}_m" for a in _XYZ)
    + tuple(f"s_{a}" for a in _XYZ)
    + tuple(f"gamma_hat_{a}" for a in _XYZ)
    + tuple(f"c_hat_{a}" for a in _XYZ)
    + tuple(f"acc_cmd_{a}_m_s2" for a in _XYZ)
    + ("thrust_n", "thrust_norm", "thrust_saturation")
    + tuple(f"{a}_cmd_rad" for a in _RPY)
    + tuple(f"rate_cmd_{a}_rad_s" for a in _RPY)
    + tuple(f"torque_{a}_n_m" for a in _RPY)
    + tuple(f"s_{a}" for a in _RPY)
    + tuple(f"gamma_hat_{a}" for a in _RPY)
    + tuple(f"c_hat_{a}" for a in _RPY)
    + ("link_age_s",)
    + ("roll_sp_rad", "pitch_sp_rad")   # attitude level: what was sent (after the lead)
)
COLUMN_INDEX = {name: i for i, name in enumerate(COLUMNS)}
# the "phase" column: the kind of mission segment being flown
PHASE_CODES: dict[SegmentKind, int] = {k: i for i, k in enumerate(SegmentKind)}


@dataclass(frozen=True)
class LogPaths:
    directory: Path

    @property
    def csv(self) -> Path:
        return self.directory / CSV_NAME

    @property
    def meta(self) -> Path:
        return self.directory / META_NAME

    @property
    def tlog(self) -> Path:
        return self.directory / TLOG_NAME


class FlightLog:
    """Append-only writer of ``flight.csv``; use as a context manager so it always closes.

    ``write(values)`` takes one value per column of ``COLUMNS`` (NaN where not applicable).
    Rows are flushed to the OS at most every ``flush_every_s`` of wall time and on close.
    """

    def __init__(self, directory: str | Path, meta: dict[str, Any] | None = None,
                 flush_every_s: float = 0.25) -> None:
        self.paths = LogPaths(Path(directory))
        self.meta: dict[str, Any] = dict(meta or {})
        self.flush_every_s = flush_every_s
        self.rows = 0
        self._fh: Any = None
        self._last_flush = 0.0

    def open(self) -> Self:
        self.paths.directory.mkdir(parents=True, exist_ok=True)
        # kept open while flying (rows stream to disk); closed in close() on every exit path
        self._fh = open(self.paths.csv, "w", encoding="ascii", buffering=1 << 16)  # noqa: SIM115
        self._fh.write(",".join(COLUMNS) + "\n")
        self._last_flush = time.monotonic()
        self.meta.setdefault("started_unix_s", time.time())
        self._write_meta()
        return self

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, values: Sequence[float]) -> None:
        if self._fh is None:
            raise AsmcError("FlightLog.write() before open()")
        if len(values) != len(COLUMNS):
            raise ValueError(f"flight log row has {len(values)} values, expected {len(COLUMNS)}")
        self._fh.write(",".join(_fmt(v) for v in values) + "\n")
        self.rows += 1
        now = time.monotonic()
        if now - self._last_flush >= self.flush_every_s:
            self._fh.flush()
            self._last_flush = now

    def flush(self) -> None:
        if self._fh is not None:
            self._fh.flush()

    def close(self, **meta: Any) -> None:
        """Flush and close the CSV and (re)write meta.json with the given extra fields."""
        self.meta.update(meta)
        if self._fh is not None:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()
            self._fh = None
        self.meta["rows"] = self.rows
        self.meta["columns"] = len(COLUMNS)
        self._write_meta()

    def _write_meta(self) -> None:
        tmp = self.paths.meta.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.meta, indent=2, default=str) + "\n")
        tmp.replace(self.paths.meta)


def _fmt(v: float) -> str:
    f = float(v)
    return "nan" if math.isnan(f) else f"{f:.9g}"


def read_flight_log(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load a log directory (or its flight.csv) into ({column: array}, meta).

    A last row cut short by a kill is dropped. Raises AsmcError naming the file when it is
    missing or its header is not this format's.
    """
    p = Path(path)
    directory = p if p.is_dir() else p.parent
    csv = directory / CSV_NAME if p.is_dir() else p
    if not csv.exists():
        raise AsmcError(f"{csv}: no flight log here (expected {CSV_NAME} in the log directory)")
    lines = csv.read_text(encoding="ascii").splitlines()
    if not lines:
        raise AsmcError(f"{csv}: empty file, expected a header line")
    header = lines[0].split(",")
    missing = [c for c in ("t_boot_s", "pos_x_m", "ref_x_m") if c not in header]
    if missing:
        raise AsmcError(f"{csv}: not an asmc-offboard flight log (missing columns {missing})")
    rows = [ln.split(",") for ln in lines[1:]]
    rows = [r for r in rows if len(r) == len(header)]
    data = np.array(rows, dtype=float) if rows else np.zeros((0, len(header)))
    meta: dict[str, Any] = {}
    meta_path = directory / META_NAME
    if meta_path.exists():
        meta = json.loads(meta_path.read_text())
    return {name: data[:, i] for i, name in enumerate(header)}, meta


def steady_state_mask(data: dict[str, np.ndarray], settle_s: float = 4.0,
                      trim_end_s: float = 2.0) -> np.ndarray:
    """Rows inside trajectory segments, from settle_s after each one starts to trim_end_s before
    it ends (its speed ramps and the transient after them excluded)."""
    t, seg, phase = data["t_mission_s"], data["segment"], data["phase"]
    mask = np.zeros(t.shape, dtype=bool)
    traj = phase == PHASE_CODES[SegmentKind.TRAJECTORY]
    for index in np.unique(seg[traj]):
        rows = traj & (seg == index)
        t0, t1 = t[rows][0], t[rows][-1]
        mask |= rows & (t >= t0 + settle_s) & (t <= t1 - trim_end_s)
    return mask


def position_rmse_m(data: dict[str, np.ndarray], mask: np.ndarray | None = None) -> float:
    """RMSE of the 3-D position error norm over the masked rows (all rows if mask is None)."""
    e = np.stack([data["err_x_m"], data["err_y_m"], data["err_z_m"]], axis=1)
    if mask is not None:
        e = e[mask]
    if e.shape[0] == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
