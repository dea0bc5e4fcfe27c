"""The autopilot's own flight log beside ours: its estimator's position and, in SITL, the
simulator's truth, to measure tracking error against both (`asmc-offboard report --autopilot-log`).

* PX4 ULog (``.ulg``, read with pyulog, the ``autopilot-logs`` extra): the estimate is
  ``vehicle_local_position`` (x, y, z NED, m, from EKF2's origin ``ref_lat/ref_lon/ref_alt``;
  the rows it flags not ``xy_valid``/``z_valid``, EKF2 still initialising, are left out), the
  truth ``vehicle_local_position_groundtruth`` (logged by SIH and Gazebo SITL; SIH's x, y, z are
  from its own origin SIH_LOC_LAT0/LON0/H0, carried in the same ref fields). Time:
  ``timestamp``, µs since boot (LOCAL_POSITION_NED.time_boot_ms is the estimate's timestamp / 1000;
  in the groundtruth topic ``timestamp`` equals ``timestamp_sample``).
* ArduPilot dataflash (``.BIN``, pymavlink's DFReader): the estimate is ``XKF1`` of EKF core 0
  (PN, PE, PD, m from the EKF origin, logged in ``ORGN`` type 0), the truth ``SIM2`` (PN, PE, PD,
  m from the simulator's home, which the log does not hold: it is ``SIM``'s Lat/Lng/Alt less
  SIM2's position, averaged). Time: ``TimeUS``, µs since boot.

Both clocks are the vehicle's boot clock, the one LOCAL_POSITION_NED.time_boot_ms carries, so
each series is interpolated at flight.csv's ``t_boot_s``. Positions are turned into ENU by
`frames.ned_to_enu`.

The truth is put in the estimator's frame, the mission's (flight.csv is the estimate on the wire):
its origin is moved onto the estimator's origin in effect at each truth sample, by the geodetic
difference of the two logged origins (`geodetic_to_ned_m`, `truth_in_estimate_frame`). Only when
a log holds no origins does `tracking_rmse` fall back to removing the median (estimate - truth)
over the second before flight.csv's first row, which also removes the estimator's error of that
second (`origin_offset_m`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from asmc_offboard import frames
from asmc_offboard.errors import AsmcError

ULOG_ESTIMATE, ULOG_TRUTH = "vehicle_local_position", "vehicle_local_position_groundtruth"
DF_ESTIMATE, DF_TRUTH, DF_TRUTH_LLA, DF_ORIGIN = "XKF1", "SIM2", "SIM", "ORGN"
ORIGIN_WINDOW_S = 1.0  # fallback without logged origins: the second before flight.csv's first row
# The earth radius each autopilot's local frame is built with: PX4's MapProjection
# (CONSTANTS_RADIUS_OF_EARTH), ArduPilot's LOCATION_SCALING_FACTOR (WGS-84 equatorial radius).
EARTH_RADIUS_PX4_M, EARTH_RADIUS_ARDUPILOT_M = 6371000.0, 6378137.0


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
    # How the truth was put in the estimator's frame, from the logged origins (e.g.
    # "ref_lat/ref_lon/ref_alt"), and by how much (m, median); None: the log holds no origins,
    # `tracking_rmse` falls back to the median offset before the flight.
    truth_origin_from: str | None = None
    truth_origin_shift_m: float | None = None


def _track(source: str, t_us: np.ndarray, ned: np.ndarray) -> PositionTrack | None:
    keep = np.isfinite(ned).all(axis=1)
    if keep.sum() < 2:
        return None
    order = np.argsort(t_us[keep], kind="stable")
    return PositionTrack(source, t_us[keep][order] / 1e6, frames.ned_to_enu(ned[keep][order]))


def geodetic_to_ned_m(lla: np.ndarray, origin_lla: np.ndarray, radius_m: float) -> np.ndarray:
    """NED (m) of points (lat deg, lon deg, alt m; shape (3,) or (n, 3)) from an origin (same
    shapes) on a sphere of radius_m, in the local tangent plane: north along the meridian, east
    along the parallel of the mean latitude. Within 1 mm of PX4's and ArduPilot's own projections
    for points within 100 m of the origin, which is all it is used for (origins, SITL homes)."""
    p, o = np.asarray(lla, dtype=float), np.asarray(origin_lla, dtype=float)
    lat_mid = np.radians((p[..., 0] + o[..., 0]) / 2)
    north = np.radians(p[..., 0] - o[..., 0]) * radius_m
    east = np.radians(p[..., 1] - o[..., 1]) * radius_m * np.cos(lat_mid)
    return np.stack([north, east, o[..., 2] - p[..., 2]], axis=-1)


def ned_to_geodetic(ned_m: np.ndarray, origin_lla: np.ndarray, radius_m: float) -> np.ndarray:
    """The inverse of `geodetic_to_ned_m`: (lat deg, lon deg, alt m) of NED points from origin."""
    n, o = np.asarray(ned_m, dtype=float), np.asarray(origin_lla, dtype=float)
    lat = o[..., 0] + np.degrees(n[..., 0] / radius_m)
    lat_mid = np.radians((lat + o[..., 0]) / 2)
    lon = o[..., 1] + np.degrees(n[..., 1] / (radius_m * np.cos(lat_mid)))
    return np.stack([lat, lon, o[..., 2] - n[..., 2]], axis=-1)


def truth_in_estimate_frame(t_truth: np.ndarray, truth_ned: np.ndarray, truth_origin: np.ndarray,
                            t_origin: np.ndarray, estimate_origin: np.ndarray,
                            radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The truth's NED (m, from its own origin truth_origin, (n, 3) lat/lon/alt per row or one (3,))
    moved to the estimator's origin in effect at each truth time: the latest of estimate_origin
    ((m, 3), rows of NaN where the estimator had none) at or before it, stamped t_origin. Rows
    before the estimator's first origin are NaN. Returns (truth NED, the shift added (n, 3))."""
    t_truth = np.asarray(t_truth, dtype=float)
    ned = np.asarray(truth_ned, dtype=float)
    own = np.broadcast_to(np.asarray(truth_origin, dtype=float), ned.shape)
    est = np.asarray(estimate_origin, dtype=float).reshape(-1, 3)
    known = np.isfinite(est).all(axis=1)
    t_known, est = np.asarray(t_origin, dtype=float)[known], est[known]
    order = np.argsort(t_known, kind="stable")
    t_known, est = t_known[order], est[order]
    i = np.searchsorted(t_known, t_truth, side="right") - 1
    shift = np.full(ned.shape, np.nan)
    has = i >= 0
    shift[has] = geodetic_to_ned_m(own[has], est[i[has]], radius_m)
    return ned + shift, shift


def _aligned(name: str, t_us: np.ndarray, ned: np.ndarray, moved: np.ndarray, shift: np.ndarray,
             origin_from: str) -> tuple[PositionTrack | None, str | None, float | None]:
    """The moved truth track, what moved it and by how much (median, m); the truth as logged (and
    no origins) when no truth row fell where the estimator had an origin."""
    track = _track(name, t_us, moved)
    ok = np.isfinite(shift).all(axis=1)
    if track is None or not ok.any():
        return _track(name, t_us, ned), None, None
    return track, origin_from, float(np.median(np.linalg.norm(shift[ok], axis=1)))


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
    topics = {d.name: d.data for d in ulog.data_list
              if d.multi_id == 0 and d.name in (ULOG_ESTIMATE, ULOG_TRUTH)}
    raw = {}
    for name, data in topics.items():
        ned = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(float)
        if name == ULOG_ESTIMATE and "xy_valid" in data and "z_valid" in data:
            ned[~((data["xy_valid"] > 0) & (data["z_valid"] > 0))] = np.nan
        raw[name] = (data["timestamp"].astype(float), ned, _ulog_origin(data))
    est = raw.get(ULOG_ESTIMATE)
    estimate = _track(ULOG_ESTIMATE, est[0], est[1]) if est else None
    truth, origin_from, shift_m = None, None, None
    if ULOG_TRUTH in raw:
        t_us, ned, own = raw[ULOG_TRUTH]
        if est is not None and np.isfinite(own).all(axis=1).any() \
                and np.isfinite(est[2]).all(axis=1).any():
            moved, shift = truth_in_estimate_frame(t_us, ned, own, est[0], est[2],
                                                   EARTH_RADIUS_PX4_M)
            truth, origin_from, shift_m = _aligned(ULOG_TRUTH, t_us, ned, moved, shift,
                                                   "ref_lat/ref_lon/ref_alt of both topics")
        else:
            truth = _track(ULOG_TRUTH, t_us, ned)
    return AutopilotLog(path, "ulog", estimate, truth, origin_from, shift_m)


def _ulog_origin(data: dict) -> np.ndarray:
    """(n, 3) lat, lon, alt of a vehicle_local_position's origin per row; NaN where it has none
    (before EKF2 sets it: ref_lat NaN, xy_global / z_global false) or the topic lacks the fields."""
    n = len(data["timestamp"])
    if not all(f in data for f in ("ref_lat", "ref_lon", "ref_alt")):
        return np.full((n, 3), np.nan)
    lla = np.stack([data["ref_lat"], data["ref_lon"], data["ref_alt"]], axis=1).astype(float)
    for flag in ("xy_global", "z_global"):
        if flag in data:
            lla[data[flag] == 0] = np.nan
    return lla


def read_dataflash(path: Path) -> AutopilotLog:
    from pymavlink import DFReader

    try:
        log = DFReader.DFReader_binary(str(path), zero_time_base=True)
    except Exception as exc:  # noqa: BLE001 - DFReader raises anything on a damaged file
        raise AsmcError(f"{path}: not a readable ArduPilot dataflash log ({exc})") from None
    names = (DF_ESTIMATE, DF_TRUTH, DF_TRUTH_LLA, DF_ORIGIN)
    rows: dict[str, list[tuple[float, float, float, float]]] = {n: [] for n in names}
    while True:
        m = log.recv_match(type=list(names))
        if m is None:
            break
        name = m.get_type()
        if name == DF_ESTIMATE and int(getattr(m, "C", 0)) != 0:
            continue  # one EKF core: core 0
        if name == DF_ORIGIN and int(getattr(m, "Type", 0)) != 0:
            continue  # type 0 is the EKF origin (1 is the AHRS home)
        if name in (DF_TRUTH_LLA, DF_ORIGIN):
            rows[name].append((float(m.TimeUS), float(m.Lat), float(m.Lng), float(m.Alt)))
        else:
            rows[name].append((float(m.TimeUS), float(m.PN), float(m.PE), float(m.PD)))
    a = {name: np.array(r, dtype=float).reshape(-1, 4) for name, r in rows.items()}
    estimate = _track(DF_ESTIMATE, a[DF_ESTIMATE][:, 0], a[DF_ESTIMATE][:, 1:])
    truth = _track(DF_TRUTH, a[DF_TRUTH][:, 0], a[DF_TRUTH][:, 1:])
    origin_from, shift_m = None, None
    home = sim_home(a[DF_TRUTH], a[DF_TRUTH_LLA])
    if truth is not None and home is not None and len(a[DF_ORIGIN]):
        origins = a[DF_ORIGIN][np.argsort(a[DF_ORIGIN][:, 0], kind="stable")]
        # ORGN is written with the log's startup messages, a few rows after the first: the
        # origin it names holds from the log's start.
        t_origin = np.concatenate([[-np.inf], origins[1:, 0]])
        t_us, ned = a[DF_TRUTH][:, 0], a[DF_TRUTH][:, 1:]
        moved, shift = truth_in_estimate_frame(t_us, ned, home, t_origin, origins[:, 1:],
                                               EARTH_RADIUS_ARDUPILOT_M)
        truth, origin_from, shift_m = _aligned(DF_TRUTH, t_us, ned, moved, shift,
                                               "ORGN, and SIM less SIM2 for SITL's home")
    return AutopilotLog(path, "dataflash", estimate, truth, origin_from, shift_m)


def sim_home(sim2: np.ndarray, sim: np.ndarray) -> np.ndarray | None:
    """ArduPilot SITL's home (lat, lon, alt), the origin of SIM2's PN/PE/PD: SIM's Lat/Lng/Alt
    (1e-7 deg and cm steps) less SIM2's position (doubles, interpolated at SIM's TimeUS), averaged
    over the flight, which averages the steps away. Rows (TimeUS, 3 values); None without both."""
    if len(sim2) < 2 or len(sim) == 0:
        return None
    sim2 = sim2[np.argsort(sim2[:, 0], kind="stable")]
    inside = (sim[:, 0] >= sim2[0, 0]) & (sim[:, 0] <= sim2[-1, 0])
    if not inside.any():
        return None
    lla = sim[inside, 1:]
    ned = np.stack([np.interp(sim[inside, 0], sim2[:, 0], sim2[:, k]) for k in (1, 2, 3)], axis=1)
    # a first guess at the home (the first SIM row less its SIM2 position), then the home as each
    # row places it about that guess, averaged
    guess = ned_to_geodetic(-ned[0], lla[0], EARTH_RADIUS_ARDUPILOT_M)
    home_ned = geodetic_to_ned_m(lla, guess, EARTH_RADIUS_ARDUPILOT_M) - ned
    return ned_to_geodetic(home_ned.mean(axis=0), guess, EARTH_RADIUS_ARDUPILOT_M)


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


def origin_offset_m(estimate: PositionTrack, truth: PositionTrack,
                    before_s: float | None = None) -> np.ndarray:
    """Median (estimate - truth) over the ORIGIN_WINDOW_S before boot time before_s (flight.csv's
    first row: the vehicle on the ground, the estimator settled), or, when that holds no rows of
    both, over the first ORIGIN_WINDOW_S where both have rows: the constant between two origins
    a log does not hold, plus the estimator's error of that second."""
    t0 = max(estimate.t_boot_s[0], truth.t_boot_s[0])
    windows = ([(before_s - ORIGIN_WINDOW_S, before_s)] if before_s is not None else []) \
        + [(t0, t0 + ORIGIN_WINDOW_S)]
    for lo, hi in windows:
        rows = (truth.t_boot_s >= lo) & (truth.t_boot_s <= hi)
        diff = estimate.at(truth.t_boot_s[rows]) - truth.pos_enu_m[rows]
        diff = diff[np.isfinite(diff).all(axis=1)]
        if len(diff):
            return np.median(diff, axis=0)
    return np.zeros(3)


def tracking_rmse(data: dict[str, np.ndarray], mask: np.ndarray, log: AutopilotLog) -> dict:
    """Position RMSE (m) of flight.csv's reference over the masked rows against: our telemetry
    (flight.csv), the autopilot's estimate and the simulator's truth, in the estimator's frame
    (moved there by the reader from the logged origins, else by `origin_offset_m`)."""
    t = data["t_boot_s"][mask]
    ref = np.stack([data[f"ref_{a}_m"][mask] for a in "xyz"], axis=1)
    ours = np.stack([data[f"pos_{a}_m"][mask] for a in "xyz"], axis=1)
    out: dict = {"rows": int(mask.sum()), "telemetry_m": _rmse(ref, ours)[0]}
    for key, track in (("estimate", log.estimate), ("truth", log.truth)):
        out[f"{key}_source"] = track.source if track is not None else None
        out[f"{key}_m"], out[f"{key}_rows"] = (_rmse(ref, track.at(t)) if track is not None
                                               else (float("nan"), 0))
    if log.estimate is not None and log.truth is not None:
        truth = log.truth
        if log.truth_origin_from is not None:
            out["truth_origin_from"] = log.truth_origin_from
            out["truth_origin_offset_m"] = log.truth_origin_shift_m
        else:
            offset = origin_offset_m(log.estimate, log.truth, float(np.nanmin(data["t_boot_s"])))
            truth = PositionTrack(truth.source, truth.t_boot_s, truth.pos_enu_m + offset)
            out["truth_m"], out["truth_rows"] = _rmse(ref, truth.at(t))
            out["truth_origin_from"] = None
            out["truth_origin_offset_m"] = float(np.linalg.norm(offset))
        out["estimate_vs_truth_m"] = _rmse(truth.at(t), log.estimate.at(t))[0]
    return out
