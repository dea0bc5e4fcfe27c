"""Robustness sweep: N randomised flights of scenario C per controller, flown as one batch.

Per flight: plant mass (payload), inertia, disturbance amplitudes/frequencies/phases, initial
position and attitude offsets, sensor noise and control-rate jitter are drawn from the ranges in
`configs/sweep.yaml` with a seeded generator. The controller always keeps the nominal model.
The flights run in the same compiled kernel as the single-vehicle path (N = 1 there).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from asmc_offboard.config import ControllerConfig, Section, VehicleParams, read_yaml
from asmc_offboard.config.packing import pack_channels, pack_controller, pack_vehicle
from asmc_offboard.core import layout as L
from asmc_offboard.core.closed_loop import empty_outputs, simulate_batch
from asmc_offboard.errors import ConfigError
from asmc_offboard.sim.scenarios import Scenario
from asmc_offboard.sim.simulate import ControllerKind

FAILURE_NAMES = {L.FAIL_DIVERGED: "diverged", L.FAIL_TILT: "tilt", L.FAIL_ROTOR: "rotor_limit"}


@dataclass(frozen=True)
class SweepRanges:
    """[lo, hi] of every randomised quantity (see configs/sweep.yaml for units)."""

    payload_fraction: tuple[float, float]
    inertia_scale: tuple[float, float]
    dist_amp_m_s2: tuple[float, float]
    dist_omega_rad_s: tuple[float, float]
    dist_step_z_m_s2: tuple[float, float]
    dist_amp_rot_rad_s2: tuple[float, float]
    init_pos_m: tuple[float, float]
    init_att_rad: tuple[float, float]
    noise_pos_m: tuple[float, float]
    noise_vel_m_s: tuple[float, float]
    noise_att_rad: tuple[float, float]
    noise_rate_rad_s: tuple[float, float]
    control_period_s: tuple[float, float]
    control_jitter: tuple[float, float]
    source: str = ""


def _range(sec: Section, name: str, lo: float, hi: float) -> tuple[float, float]:
    a, b = sec.vector(name, 2, lo, hi)
    if a > b:
        raise ConfigError(sec.path, sec.key(name), f"= [{a:g}, {b:g}]: lo must not exceed hi")
    return a, b


def load_sweep_config(path: str | Path) -> SweepRanges:
    """The randomised ranges (configs/sweep.yaml) at ``path``."""
    path = Path(path)
    root = Section(read_yaml(path), path, "")
    root.reject_unknown({"sweep"})
    s = root.section("sweep")
    s.reject_unknown({"payload_fraction", "inertia_scale", "disturbance", "initial", "noise",
                      "control"})
    d, i, n, c = s.section("disturbance"), s.section("initial"), s.section("noise"), s.section("control")
    d.reject_unknown({"amp_m_s2", "omega_rad_s", "step_z_m_s2", "amp_rot_rad_s2"})
    i.reject_unknown({"position_offset_m", "attitude_offset_rad"})
    n.reject_unknown({"position_m", "velocity_m_s", "attitude_rad", "rate_rad_s"})
    c.reject_unknown({"period_s", "jitter"})
    return SweepRanges(
        payload_fraction=_range(s, "payload_fraction", 0.0, 2.0),
        inertia_scale=_range(s, "inertia_scale", 0.1, 10.0),
        dist_amp_m_s2=_range(d, "amp_m_s2", 0.0, 20.0),
        dist_omega_rad_s=_range(d, "omega_rad_s", 0.0, 100.0),
        dist_step_z_m_s2=_range(d, "step_z_m_s2", -20.0, 20.0),
        dist_amp_rot_rad_s2=_range(d, "amp_rot_rad_s2", 0.0, 100.0),
        init_pos_m=_range(i, "position_offset_m", -10.0, 10.0),
        init_att_rad=_range(i, "attitude_offset_rad", -0.5, 0.5),
        noise_pos_m=_range(n, "position_m", 0.0, 1.0),
        noise_vel_m_s=_range(n, "velocity_m_s", 0.0, 1.0),
        noise_att_rad=_range(n, "attitude_rad", 0.0, 0.2),
        noise_rate_rad_s=_range(n, "rate_rad_s", 0.0, 1.0),
        control_period_s=_range(c, "period_s", 1e-4, 0.05),
        control_jitter=_range(c, "jitter", 0.0, 0.9),
        source=str(path))


@dataclass(frozen=True)
class FlightSet:
    """N randomised flights, packed for the kernel (leading axis = flight)."""

    x0: np.ndarray      # (N, 12)
    vp: np.ndarray      # (N, NVP) true plant
    pr: np.ndarray      # (N, NPR) mass schedule and disturbances
    so: np.ndarray      # (N, NSO) noise, control period/jitter, per-flight seed
    rp: np.ndarray      # (N, NRP) reference
    payload_fraction: np.ndarray

    @property
    def n(self) -> int:
        return self.x0.shape[0]

    def subset(self, idx) -> FlightSet:
        return FlightSet(self.x0[idx], self.vp[idx], self.pr[idx], self.so[idx], self.rp[idx],
                         self.payload_fraction[idx])


def sample_flights(ranges: SweepRanges, scenario: Scenario, nominal: VehicleParams, n: int,
                   seed: int) -> FlightSet:
    """Draw n flights; the same (ranges, scenario, n, seed) always gives the same flights."""
    if n < 1:
        raise ValueError(f"n must be ≥ 1, got {n}")
    rng = np.random.default_rng(seed)

    def u(r, size=None):
        return rng.uniform(r[0], r[1], size)

    base_pr = scenario.profile.pack()
    vp = np.tile(pack_vehicle(nominal), (n, 1))
    pr = np.zeros((n, L.NPR))
    so = np.zeros((n, L.NSO))
    x0 = np.zeros((n, L.NX))
    payload = u(ranges.payload_fraction, n)
    for k in range(n):
        vp[k, L.VP_IX:L.VP_IZ + 1] *= u(ranges.inertia_scale, 3)
        pr[k, L.PR_M0] = nominal.mass_kg * (1.0 + payload[k])
        pr[k, L.PR_M1] = nominal.mass_kg
        pr[k, L.PR_T0], pr[k, L.PR_T1] = base_pr[L.PR_T0], base_pr[L.PR_T1]
        if pr[k, L.PR_T1] <= pr[k, L.PR_T0]:       # a scenario with no discharge: C's schedule
            pr[k, L.PR_T0], pr[k, L.PR_T1] = 5.0, 25.0
        for j in range(6):
            b = L.PR_DIST + 6 * j
            amp = u(ranges.dist_amp_m_s2) if j < 3 else u(ranges.dist_amp_rot_rad_s2)
            pr[k, b:b + 3] = amp, u(ranges.dist_omega_rad_s), rng.uniform(0.0, 2 * np.pi)
            if j == 2:
                pr[k, b + 4], pr[k, b + 5] = u(ranges.dist_step_z_m_s2), 20.0
        x0[k, 0:3] = u(ranges.init_pos_m, 3)
        x0[k, 6:9] = u(ranges.init_att_rad, 3)
        so[k, L.SO_NPOS], so[k, L.SO_NVEL] = u(ranges.noise_pos_m), u(ranges.noise_vel_m_s)
        so[k, L.SO_NATT], so[k, L.SO_NRATE] = u(ranges.noise_att_rad), u(ranges.noise_rate_rad_s)
        so[k, L.SO_TCTRL] = max(u(ranges.control_period_s), scenario.dt_s)
        so[k, L.SO_JITTER] = u(ranges.control_jitter)
        so[k, L.SO_SEED] = float(rng.integers(0, 2**31 - 1))
    rp = np.tile(scenario.reference.params, (n, 1))
    return FlightSet(x0, vp, pr, so, rp, payload)


def fly_batch(kind: ControllerKind | str, flights: FlightSet, ctrl: ControllerConfig,
              nominal: VehicleParams, scenario: Scenario, log_every: int = 0,
              duration_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Fly every flight with one controller. Returns (summary (N, NSUM), logs (N, n_log, NLOG))."""
    kind = ControllerKind(kind)
    n = flights.n
    duration = scenario.duration_s if duration_s is None else duration_s
    n_steps = int(round(duration / scenario.dt_s))
    ss_step = int(round(scenario.steady_state_from_s / scenario.dt_s))
    logs, summary = empty_outputs(n, n_steps, log_every)
    cp = np.tile(pack_controller(ctrl, nominal), (n, 1))
    chp = np.ascontiguousarray(np.tile(pack_channels(ctrl), (n, 1, 1)))
    simulate_batch(kind.code, flights.x0, np.zeros((n, L.NCS)), cp, chp, flights.vp, flights.pr,
                   flights.so, flights.rp, n_steps, scenario.dt_s, ss_step, log_every, logs,
                   summary)
    return summary, logs


@dataclass(frozen=True)
class Distribution:
    mean: float
    p50: float
    p90: float
    p95: float
    p99: float
    max: float

    @classmethod
    def of(cls, x: np.ndarray) -> Distribution:
        if x.size == 0:
            return cls(*([float("nan")] * 6))
        p = np.percentile(x, [50, 90, 95, 99])
        return cls(float(np.mean(x)), *(float(v) for v in p), float(np.max(x)))


@dataclass(frozen=True)
class SweepStats:
    """One controller's results over the sweep (statistics over the flights that did not fail)."""

    n: int
    failure_rate: float
    failures: dict[str, int]
    ss_rmse_m: Distribution
    max_err_ss_m: Distribution
    thrust_tv_n: Distribution

    def to_dict(self) -> dict:
        return asdict(self)


def per_flight(summary: np.ndarray) -> dict[str, np.ndarray]:
    """Per-flight metrics from the kernel summary."""
    n_ss = np.maximum(summary[:, L.S_SS_N], 1.0)
    return {"ss_rmse_m": np.sqrt(summary[:, L.S_SS_SQ] / n_ss),
            "max_err_ss_m": summary[:, L.S_MAX_ERR_SS], "thrust_tv_n": summary[:, L.S_TV_U1],
            "failed": summary[:, L.S_FAILED].astype(int)}


def statistics(summary: np.ndarray) -> SweepStats:
    f = per_flight(summary)
    ok = f["failed"] == 0
    fails = {name: int(np.sum(f["failed"] == code)) for code, name in FAILURE_NAMES.items()}
    return SweepStats(n=int(summary.shape[0]), failure_rate=float(np.mean(~ok)), failures=fails,
                      ss_rmse_m=Distribution.of(f["ss_rmse_m"][ok]),
                      max_err_ss_m=Distribution.of(f["max_err_ss_m"][ok]),
                      thrust_tv_n=Distribution.of(f["thrust_tv_n"][ok]))


def table(stats: dict[str, SweepStats]) -> str:
    head = (f"{'controller':<10} {'n':>5} {'fail %':>7} {'RMSE p50':>9} {'p95':>8} {'p99':>8} "
            f"{'max|e| p95':>11} {'thrust TV p50':>14} {'TV p95':>10}")
    lines = [head, "-" * len(head)]
    for name, s in stats.items():
        lines.append(f"{name:<10} {s.n:5d} {100 * s.failure_rate:7.1f} {s.ss_rmse_m.p50:9.4f} "
                     f"{s.ss_rmse_m.p95:8.4f} {s.ss_rmse_m.p99:8.4f} {s.max_err_ss_m.p95:11.4f} "
                     f"{s.thrust_tv_n.p50:14.4g} {s.thrust_tv_n.p95:10.4g}")
    lines.append("RMSE and max|e|: 3-D position error in the steady-state window [m]; TV: Σ|Δu1| [N]")
    return "\n".join(lines)
