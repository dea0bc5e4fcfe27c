"""The autopilot's own flight log beside ours: its estimator's position and, in SITL, the
simulator's truth, to measure tracking error against both (`asmc-offboard report --autopilot-log`).

* PX4 ULog (``.ulg``, read with pyulog, the ``autopilot-logs`` extra): the estimate is
  ``vehicle_local_position`` (x, y, z NED, m), the truth ``vehicle_local_position_groundtruth``
  (logged by SIH and Gazebo SITL). Time: ``timestamp``, µs since boot.
* ArduPilot dataflash (``.BIN``, pymavlink's DFReader): the estimate is ``XKF1`` of EKF core 0
  (PN, PE, PD, m from the EKF origin), the truth ``SIM2`` (PN, PE, PD, m from the simulator's
  home). Time: ``TimeUS``, µs since boot.

Both clocks are the vehicle's boot clock, the one LOCAL_POSITION_NED.time_boot_ms carries, so
each series is interpolated at flight.csv's ``t_boot_s``. Positions are turned into ENU by
`frames.ned_to_enu`. The truth's origin may differ from the estimator's by a constant (home vs
EKF origin): `tracking_rmse` removes the median offset of the first second of the log (the
vehicle standing on the ground) and reports its size.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asmc_offboard import frames
from asmc_offboard.errors import AsmcError

ULOG_ESTIMATE, ULOG_TRUTH = "vehicle_local_position", "vehicle_local_position_groundtruth"
DF_ESTIMATE, DF_TRUTH = "XKF1", "SIM2"
ORIGIN_WINDOW_S = 1.0  # the first second of the log: on the ground, where origins are compared


@dataclass(frozen=True)
class PositionTrack:
    """One position series: its source name, vehicle boot time (s) and ENU position (n, 3) in m."""

    source: str
    t_boot_s: np.ndarray
    pos_enu_m: np.ndarray

    def at(self, t_boot_s: np.ndarray) -> np.ndarray:
        """The position interpolated at these boot times; NaN outside the series."""
        out = np.full((len(t_boot_s), 3), np.nan)
        inside = (t_boot_s >= self.t_boot_s[0]) & (t_boot_s <= self.t_boot_s[-1])
        for k in range(3):
            out[inside, k] = np.interp(t_boot_s[inside], self.t_boot_s, self.pos_enu_m[:, k])
        return out


@dataclass(frozen=True)
class AutopilotLog:
    """What an autopilot log holds for tracking: the estimate, and the truth when simulated."""

    path: Path
    kind: str  # "ulog" or "dataflash"
    estimate: PositionTrack | None
    truth: PositionTrack | None


def _track(source: str, t_us: np.ndarray, ned: np.ndarray) -> PositionTrack | None:
    keep = np.isfinite(ned).all(axis=1)
    if keep.sum() < 2:
        return None
    order = np.argsort(t_us[keep], kind="stable")
    return PositionTrack(source, t_us[keep][order] / 1e6, frames.ned_to_enu(ned[keep][order]))


def read_ulog(path: Path) -> AutopilotLog:
    try:
        from pyulog import ULog
    except ImportError:
        raise AsmcError("reading a PX4 ULog needs pyulog, which is not installed: "
                        "pip install 'asmc-offboard[autopilot-logs]'") from None
    try:
        ulog = ULog(str(path), [ULOG_ESTIMATE, ULOG_TRUTH])
    except Exception as exc:  # noqa: BLE001 - pyulog raises anything on a damaged file
        raise AsmcError(f"{path}: not a readable PX4 ULog ({exc})") from None
    tracks = {}
    for d in ulog.data_list:
        if d.multi_id == 0 and d.name in (ULOG_ESTIMATE, ULOG_TRUTH):
            ned = np.stack([d.data["x"], d.data["y"], d.data["z"]], axis=1).astype(float)
            tracks[d.name] = _track(d.name, d.data["timestamp"].astype(float), ned)
    return AutopilotLog(path, "ulog", tracks.get(ULOG_ESTIMATE), tracks.get(ULOG_TRUTH))


def read_dataflash(path: Path) -> AutopilotLog:
    from pymavlink import DFReader

    try:
        log = DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as exc:  # noqa: BLE001 - DFReader raises anything on a damaged file
        raise AsmcError(f"{path}: not a readable ArduPilot dataflash log ({exc})") from None
    rows: dict[str, list[tuple[float, float, float, float]]] = {DF_ESTIMATE: [], DF_TRUTH: []}
    while True:
        m = log.recv_match(type=[DF_ESTIMATE, DF_TRUTH])
        if m is None:
            break
        name = m.get_type()
        if name == DF_ESTIMATE and int(getattr(m, "C", 0)) != 0:
            continue  # one EKF core: core 0
        rows[name].append((float(m.TimeUS), float(m.PN), float(m.PE), float(m.PD)))
    tracks = {}
    for name, r in rows.items():
        a = np.array(r, dtype=float).reshape(-1, 4)
        tracks[name] = _track(name, a[:, 0], a[:, 1:])
    return AutopilotLog(path, "dataflash", tracks[DF_ESTIMATE], tracks[DF_TRUTH])


def read_autopilot_log(path: str | Path) -> AutopilotLog:
    """A PX4 ULog (.ulg) or ArduPilot dataflash log (.bin), by suffix; AsmcError naming the
    file for anything else."""
    p = Path(path)
    if not p.is_file():
        raise AsmcError(f"{p}: no such autopilot log file")
    suffix = p.suffix.lower()
    if suffix == ".ulg":
        return read_ulog(p)
    if suffix == ".bin":
        return read_dataflash(p)
    raise AsmcError(f"{p}: not an autopilot log this reads (PX4 .ulg or ArduPilot .BIN)")


def find_autopilot_log(log_dir: Path) -> Path | None:
    """The one .ulg / .BIN file in a fly log folder, if the user copied it there."""
    found = sorted(q for q in log_dir.iterdir() if q.suffix.lower() in (".ulg", ".bin"))
    return found[0] if len(found) == 1 else None


def _rmse(ref: np.ndarray, pos: np.ndarray) -> tuple[float, int]:
    ok = np.isfinite(pos).all(axis=1)
    if not ok.any():
        return float("nan"), 0
    return float(np.sqrt(np.mean(np.sum((pos[ok] - ref[ok]) ** 2, axis=1)))), int(ok.sum())


def origin_offset_m(estimate: PositionTrack, truth: PositionTrack) -> np.ndarray:
    """Median (estimate - truth) over the first ORIGIN_WINDOW_S of the truth: the constant between
    the two origins, measured while the vehicle stands still."""
    t0 = truth.t_boot_s[0]
    rows = truth.t_boot_s <= t0 + ORIGIN_WINDOW_S
    est = estimate.at(truth.t_boot_s[rows])
    diff = est - truth.pos_enu_m[rows]
    diff = diff[np.isfinite(diff).all(axis=1)]
    return np.median(diff, axis=0) if len(diff) else np.zeros(3)


def tracking_rmse(data: dict[str, np.ndarray], mask: np.ndarray, log: AutopilotLog) -> dict:
    """Position RMSE (m) of flight.csv's reference over the masked rows against: our telemetry
    (flight.csv), the autopilot's estimate and the simulator's truth (origin offset removed)."""
    t = data["t_boot_s"][mask]
    ref = np.stack([data[f"ref_{a}_m"][mask] for a in "xyz"], axis=1)
    ours = np.stack([data[f"pos_{a}_m"][mask] for a in "xyz"], axis=1)
    out: dict = {"rows": int(mask.sum()), "telemetry_m": _rmse(ref, ours)[0]}
    for key, track in (("estimate", log.estimate), ("truth", log.truth)):
        out[f"{key}_source"] = track.source if track is not None else None
        out[f"{key}_m"], out[f"{key}_rows"] = (_rmse(ref, track.at(t)) if track is not None
                                               else (float("nan"), 0))
    if log.estimate is not None and log.truth is not None:
        offset = origin_offset_m(log.estimate, log.truth)
        shifted = PositionTrack(log.truth.source, log.truth.t_boot_s, log.truth.pos_enu_m + offset)
        out["truth_m"], out["truth_rows"] = _rmse(ref, shifted.at(t))
        out["truth_origin_offset_m"] = float(np.linalg.norm(offset))
        out["estimate_vs_truth_m"] = _rmse(shifted.at(t), log.estimate.at(t))[0]
    return out
