"""Per-control-cycle flight log: a CSV file with one header line, plus a JSON sidecar.

A log directory holds
  - ``flight.csv``: one row per control cycle (SI units, ENU world / FLU body, angles in rad), the
    columns of ``COLUMNS`` that carry data at the flight's command level (``level_columns``: the
    inner loop's at the rates level only, the roll/pitch sent at the attitude level only). CSV with a header was chosen over ``.npz`` because rows reach the disk while
    flying: a controller that is killed still leaves every row up to its last flush (<= 0.25 s).
  - ``meta.json``: mission, autopilot, command level, hover thrust, exit reason, row count, and
    ``segment_kind_codes``, the names of flight.csv's ``segment_kind`` integers ({"0": "hold"...}),
    ``columns`` (flight.csv's header, in order) and ``columns_omitted`` (what was left out, why).
    Logs written before the columns were chosen by level hold all of ``COLUMNS`` and read the same.
  - ``flight.tlog``: the raw MAVLink stream, written by the link layer (MAVExplorer / QGC open it).

``read_flight_log(dir)`` loads the CSV back into a dict of numpy arrays (for ``report``).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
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
Vec3 = tuple[float, float, float]


def _col(*names: str) -> Any:
    """A LogRow field and the CSV columns it fills (one per element of a vector field)."""
    return field(metadata={"columns": names})


def _xyz(pattern: str) -> Any:
    return _col(*(pattern.format(a) for a in _XYZ))


def _rpy(pattern: str) -> Any:
    return _col(*(pattern.format(a) for a in _RPY))


@dataclass(frozen=True)
class InnerLoopRecord:
    """The companion's own inner loop (rates level) in one cycle; NaN where it does not run."""

    rate_cmd_rad_s: Vec3 = _rpy("rate_cmd_{}_rad_s")
    torque_n_m: Vec3 = _rpy("torque_{}_n_m")
    s: Vec3 = _rpy("s_{}")
    gamma_hat: Vec3 = _rpy("gamma_hat_{}")
    c_hat: Vec3 = _rpy("c_hat_{}")


NAN3 = (math.nan, math.nan, math.nan)
INNER_NOT_RUN = InnerLoopRecord(NAN3, NAN3, NAN3, NAN3, NAN3)


@dataclass(frozen=True)
class LogRow:
    """One control cycle of the flight log, every value by name. `COLUMNS` (the CSV header) is
    this class's fields in order, each spelled out into its columns."""

    t_boot_s: float = _col("t_boot_s")
    t_mission_s: float = _col("t_mission_s")
    dt_s: float = _col("dt_s")
    segment: int = _col("segment")                # index of the mission segment being flown
    segment_kind: int = _col("segment_kind")      # its kind: SEGMENT_KIND_CODES
    ref_pos_enu_m: Vec3 = _xyz("ref_{}_m")
    ref_vel_enu_m_s: Vec3 = _xyz("ref_v{}_m_s")
    ref_acc_enu_m_s2: Vec3 = _xyz("ref_a{}_m_s2")
    ref_yaw_rad: float = _col("ref_yaw_rad")
    pos_enu_m: Vec3 = _xyz("pos_{}_m")
    vel_enu_m_s: Vec3 = _xyz("vel_{}_m_s")
    euler_rad: Vec3 = _rpy("{}_rad")
    body_rates_flu_rad_s: Vec3 = _rpy("rate_{}_rad_s")
    err_enu_m: Vec3 = _xyz("err_{}_m")
    s: Vec3 = _xyz("s_{}")                        # the outer loop's
    gamma_hat: Vec3 = _xyz("gamma_hat_{}")
    c_hat: Vec3 = _xyz("c_hat_{}")
    acc_cmd_enu_m_s2: Vec3 = _xyz("acc_cmd_{}_m_s2")
    thrust_n: float = _col("thrust_n")
    thrust_norm: float = _col("thrust_norm")
    thrust_saturation: int = _col("thrust_saturation")
    att_cmd_rad: Vec3 = _rpy("{}_cmd_rad")         # the outer loop's attitude command
    inner: InnerLoopRecord = field(metadata={"record": InnerLoopRecord})
    link_age_s: float = _col("link_age_s")
    # attitude level: the roll and pitch sent (after the lead); NaN at the rates level
    att_sent_rad: tuple[float, float] = _col("roll_sp_rad", "pitch_sp_rad")
    # the mean of the vehicle's motor outputs (SERVO_OUTPUT_RAW, 1000..2000 us -> 0..1) as the
    # autopilot last reported them; NaN when none was received (Telemetry.motor_out_mean)
    motor_out_mean: float = field(default=math.nan, metadata={"columns": ("motor_out_mean",)})

    def values(self) -> list[float]:
        """The row in COLUMNS order; ValueError if a vector field has the wrong length."""
        return _flatten(self)


def _columns(cls: type) -> tuple[str, ...]:
    out: list[str] = []
    for f in fields(cls):
        out += _columns(f.metadata["record"]) if "record" in f.metadata else f.metadata["columns"]
    return tuple(out)


def _flatten(record: Any) -> list[float]:
    out: list[float] = []
    for f in fields(record):
        value = getattr(record, f.name)
        if "record" in f.metadata:
            out += _flatten(value)
            continue
        names = f.metadata["columns"]
        vals = [value] if len(names) == 1 else list(value)
        if len(vals) != len(names):
            raise ValueError(f"log field {f.name} has {len(vals)} values, expected {len(names)}")
        out += vals
    return out


COLUMNS: tuple[str, ...] = _columns(LogRow)
COLUMN_INDEX = {name: i for i, name in enumerate(COLUMNS)}
INNER_COLUMNS: tuple[str, ...] = _columns(InnerLoopRecord)
SENT_COLUMNS: tuple[str, ...] = ("roll_sp_rad", "pitch_sp_rad")
# what each command level leaves out of flight.csv, and why (meta.json's columns_omitted)
OMITTED_BY_LEVEL: dict[str, tuple[tuple[str, ...], str]] = {
    "attitude": (INNER_COLUMNS, "attitude level: the autopilot runs the inner loop, not us"),
    "rates": (SENT_COLUMNS, "rates level: no attitude setpoint is sent"),
}


def level_columns(level: str | None) -> tuple[str, ...]:
    """The columns that carry data at this command level ("attitude", "rates"; None: all)."""
    if level is None:
        return COLUMNS
    if level not in OMITTED_BY_LEVEL:
        raise ValueError(f"level {level!r}: expected one of {sorted(OMITTED_BY_LEVEL)}")
    dropped = set(OMITTED_BY_LEVEL[level][0])
    return tuple(c for c in COLUMNS if c not in dropped)
SEGMENT_KIND_CODES: dict[SegmentKind, int] = {k: i for i, k in enumerate(SegmentKind)}
# logs written before a rename read the same: the old column name -> today's
LEGACY_COLUMNS = {"phase": "segment_kind",
                  **{f"torque_{a}_nm": f"torque_{a}_n_m" for a in _RPY}}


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

    ``write(row)`` takes a `LogRow`; ``write_values(values)`` one value per column of ``COLUMNS``
    (NaN where not applicable), for tools that build rows themselves. Only the columns of
    ``level_columns(meta["level"])`` reach the file (all of them when meta has no level).
    Rows are flushed to the OS at most every ``flush_every_s`` of wall time and on close.
    """

    def __init__(self, directory: str | Path, meta: dict[str, Any] | None = None,
                 flush_every_s: float = 0.25) -> None:
        self.paths = LogPaths(Path(directory))
        self.meta: dict[str, Any] = dict(meta or {})
        self.flush_every_s = flush_every_s
        level = self.meta.get("level")
        self.columns = level_columns(level)
        self._keep = [COLUMN_INDEX[c] for c in self.columns]
        self._omitted = ({"columns": list(OMITTED_BY_LEVEL[level][0]),
                          "why": OMITTED_BY_LEVEL[level][1]} if level is not None else None)
        self.rows = 0
        self._fh: Any = None
        self._last_flush = 0.0

    def open(self) -> Self:
        self.paths.directory.mkdir(parents=True, exist_ok=True)
        # kept open while flying (rows stream to disk); closed in close() on every exit path
        self._fh = open(self.paths.csv, "w", encoding="ascii", buffering=1 << 16)  # noqa: SIM115
        self._fh.write(",".join(self.columns) + "\n")
        self._last_flush = time.monotonic()
        self.meta.setdefault("started_unix_s", time.time())
        # the log reads without this package: what the integer codes of flight.csv mean
        self.meta.setdefault("segment_kind_codes",
                             {str(code): kind.value for kind, code in SEGMENT_KIND_CODES.items()})
        self.meta["columns"] = list(self.columns)
        self.meta["columns_omitted"] = self._omitted
        self._write_meta()
        return self

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write(self, row: LogRow) -> None:
        self.write_values(row.values())

    def write_values(self, values: Sequence[float]) -> None:
        if self._fh is None:
            raise AsmcError("FlightLog.write() before open()")
        if len(values) != len(COLUMNS):
            raise ValueError(f"flight log row has {len(values)} values, expected {len(COLUMNS)}")
        self._fh.write(",".join(_fmt(values[i]) for i in self._keep) + "\n")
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
        self.meta["columns"] = list(self.columns)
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
    if csv.suffix.lower() == ".tlog":
        raise AsmcError(f"{csv}: is the raw MAVLink recording (open it with MAVExplorer or "
                        f"mavlogdump.py); pass the log folder {directory} or its {CSV_NAME}")
    try:
        lines = csv.read_text(encoding="ascii").splitlines()
    except UnicodeDecodeError:
        raise AsmcError(f"{csv}: is not a text {CSV_NAME} (binary data); pass the log folder "
                        f"written by fly or its {CSV_NAME}") from None
    if not lines:
        raise AsmcError(f"{csv}: empty file, expected a header line")
    header = [LEGACY_COLUMNS.get(c, c) for c in lines[0].split(",")]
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
    t, seg, kind = data["t_mission_s"], data["segment"], data["segment_kind"]
    mask = np.zeros(t.shape, dtype=bool)
    traj = kind == SEGMENT_KIND_CODES[SegmentKind.TRAJECTORY]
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
