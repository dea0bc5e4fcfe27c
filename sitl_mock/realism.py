"""The realism model: what makes the mock fly like real PX4 SIH / ArduPilot SITL in closed loop.

`RealisticSim` wraps `asmc_offboard.sim.vehicle_sim.VehicleSim` (the project's one simulator; the
linear drag is a term of its dynamics, `VP_KDV`) with the same command / advance / state
interface, and adds what the real autopilots showed (configs/realism.yaml says where each number
came from):

* companion setpoints (attitude + thrust, body rates + thrust) reach the vehicle's own inner loop
  through a pure delay, a first-order lag and a rate limit (the lumped response of the autopilot's
  attitude and rate controllers as seen from the link);
* the collective thrust lags the command by the motors' time constant (SIH_T_TAU);
* the state the autopilot reports is the truth plus an estimate error: per axis a first-order
  Gauss-Markov process (std ``sigma``, correlation time ``tau_s``), low-passed (``smooth_s``),
  plus white noise, position and velocity on the vehicle's heading axes (forward, left, up),
  attitude on roll / pitch / yaw; the reported position may also follow the true motion
  (- ``lag_s`` x true velocity + ``accel_s2`` x true acceleration, as ArduPilot's EKF position
  did against SITL's truth);
* the true thrust curve: ``thrust_n = thrust_norm / hover_norm * m g`` with the *true* hover
  thrust, which differs from the autopilot's hover parameter as it did on the real vehicles;
* ArduPilot only: the ground spool-up before a GUIDED attitude-target takeoff (``spool_up_s``).

The autopilot's own position cascade (takeoff, hold, land) is passed through unshaped. Everything
advances on simulated time in autopilot ticks and draws its noise from a generator seeded with
``--seed``, so the same seed and commands give the same flight at any speedup.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from asmc_offboard.config import Section, read_yaml
from asmc_offboard.errors import ConfigError
from asmc_offboard.sim.vehicle_sim import VehicleSim, VehicleState

PERSONALITIES = ("px4", "ardupilot")
_ESTIMATE_KEYS = ("pos_m", "vel_m_s", "att_rad")


@dataclass(frozen=True)
class Response:
    """Setpoint -> inner-loop input: delay [s], first-order time constants per axis [s], rate
    limit per axis [unit/s] (0: none)."""

    delay_s: tuple[float, float, float]
    time_constant_s: tuple[float, float, float]
    rate_limit: tuple[float, float, float]


@dataclass(frozen=True)
class Channel:
    """Estimate error of one quantity on three axes: Gauss-Markov std and correlation time, white
    std, and the time constant of a low-pass after the Gauss-Markov process (0: none; the real
    estimators' error spectra fall faster than first order above ~1 Hz; the low-passed process's
    std is ``sigma * sqrt(tau_s / (tau_s + smooth_s))``). Position only, the part that follows the
    true motion: it reports truth - lag_s * true velocity + accel_s2 * true acceleration."""

    sigma: tuple[float, float, float]
    tau_s: tuple[float, float, float]
    white: tuple[float, float, float]
    smooth_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lag_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # the true acceleration in the accel_s2 term, low-passed with this time constant [s] (0:
    # as it is each tick): an estimator's error is smooth even where SITL's turbulence changes
    # the true acceleration every step
    accel_smooth_s: float = 0.0


@dataclass(frozen=True)
class RealismModel:
    """One personality's numbers (see configs/realism.yaml)."""

    attitude: Response
    rates: Response
    hover_norm: float
    motor_time_constant_s: float
    drag_1_s: float
    estimate: dict[str, Channel]
    telemetry_quantum_s: float
    spool_up_s: float = 0.0
    source: str = ""


def _triple(sec: Section, name: str, lo: float, hi: float,
            default: float | None = None) -> tuple[float, float, float]:
    """One number for all three axes, or a list of three, each in [lo, hi]."""
    if name not in sec.data and default is not None:
        return (float(default),) * 3
    if isinstance(sec.data.get(name), list | tuple):
        return sec.vector(name, 3, lo, hi)  # type: ignore[return-value]
    return (sec.number(name, lo, hi),) * 3


def _response(sec: Section) -> Response:
    return Response(delay_s=_triple(sec, "delay_s", 0.0, 0.5),
                    time_constant_s=_triple(sec, "time_constant_s", 0.0, 2.0),
                    rate_limit=_triple(sec, "rate_limit", 0.0, 100.0, default=0.0))


def load_realism(personality: str, path: Path | str) -> RealismModel:
    """The realism model of ``personality`` (px4 | ardupilot) from ``path`` (configs/realism.yaml),
    read and checked by the configs' one reader: a bad value is a ConfigError naming the file, the
    dotted key and what is allowed."""
    if personality not in PERSONALITIES:
        raise ConfigError(str(path), "<personality>",
                          f"{personality!r} is not allowed; allowed: px4, ardupilot")
    sec = Section(read_yaml(path), path, "").section(personality)
    thrust = sec.section("thrust")
    est = sec.section("estimate")
    channels = {}
    for key in _ESTIMATE_KEYS:
        c = est.section(key)
        channels[key] = Channel(sigma=_triple(c, "sigma", 0.0, 10.0),
                                tau_s=_triple(c, "tau_s", 1e-3, 1e3),
                                white=_triple(c, "white", 0.0, 10.0, default=0.0),
                                smooth_s=_triple(c, "smooth_s", 0.0, 5.0, default=0.0),
                                lag_s=_triple(c, "lag_s", 0.0, 0.5, default=0.0),
                                accel_s2=_triple(c, "accel_s2", -1.0, 1.0, default=0.0),
                                accel_smooth_s=c.number("accel_smooth_s", 0.0, 5.0, default=0.0))
        for motion in ("lag_s", "accel_s2", "accel_smooth_s"):
            if key != "pos_m" and motion in c.data:
                raise ConfigError(str(path), c.key(motion),
                                  f"= {c.data[motion]!r} is not allowed; allowed: only under pos_m "
                                  "(the position's error that follows the true motion)")
    return RealismModel(
        attitude=_response(sec.section("attitude")),
        rates=_response(sec.section("rates")),
        hover_norm=thrust.number("hover_norm", 0.05, 0.95),
        motor_time_constant_s=thrust.number("motor_time_constant_s", 0.0, 0.5),
        drag_1_s=sec.number("drag_1_s", 0.0, 10.0),
        estimate=channels,
        telemetry_quantum_s=sec.section("telemetry").number("quantum_s", 0.0, 0.1),
        spool_up_s=thrust.number("spool_up_s", 0.0, 10.0, default=0.0),
        source=sec.text("source", default=""))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class _Shaper:
    """Delay line + first-order lag + rate limit on three axes, stepped once per tick."""

    def __init__(self, resp: Response, tick_s: float, wrap_last: bool) -> None:
        self.resp = resp
        self.tick_s = tick_s
        self.wrap_last = wrap_last
        self._n = [max(0, round(d / tick_s)) for d in resp.delay_s]
        self._lines: list[deque] = [deque() for _ in range(3)]
        self.y = np.zeros(3)
        self.active = False

    def reset(self, y0) -> None:
        self.y = np.array(y0, dtype=float)
        for line in self._lines:
            line.clear()
        self.active = True

    def step(self, u) -> np.ndarray:
        for i in range(3):
            line = self._lines[i]
            line.append(float(u[i]))
            while len(line) > self._n[i] + 1:
                line.popleft()
            target = line[0] if len(line) > self._n[i] else self.y[i]
            err = target - self.y[i]
            if self.wrap_last and i == 2:
                err = _wrap(err)
            tau = self.resp.time_constant_s[i]
            step = err if tau <= 0.0 else err * (1.0 - math.exp(-self.tick_s / tau))
            lim = self.resp.rate_limit[i] * self.tick_s
            if lim > 0.0:
                step = min(max(step, -lim), lim)
            self.y[i] += step
            if self.wrap_last and i == 2:
                self.y[i] = _wrap(self.y[i])
        return self.y


class EstimateError:
    """Gauss-Markov + white estimate error for position, velocity and attitude, per tick."""

    def __init__(self, channels: dict[str, Channel], tick_s: float, seed: int) -> None:
        self._rng = np.random.default_rng(np.random.SeedSequence([int(seed), 12]))
        sig = np.array([channels[k].sigma for k in _ESTIMATE_KEYS]).ravel()
        tau = np.array([channels[k].tau_s for k in _ESTIMATE_KEYS]).ravel()
        self._a = np.exp(-tick_s / tau)
        self._b = sig * np.sqrt(1.0 - self._a ** 2)
        self._white = np.array([channels[k].white for k in _ESTIMATE_KEYS]).ravel()
        smooth = np.array([channels[k].smooth_s for k in _ESTIMATE_KEYS]).ravel()
        self._k_smooth = np.where(smooth > 0.0, 1.0 - np.exp(-tick_s / np.maximum(smooth, 1e-9)),
                                  1.0)
        self._gm = sig * self._rng.standard_normal(9)  # stationary from the start
        self._lp = self._gm.copy()
        self.current = self._gm.copy()

    def step(self) -> np.ndarray:
        n = self._rng.standard_normal(18)
        self._gm = self._a * self._gm + self._b * n[:9]
        self._lp += self._k_smooth * (self._gm - self._lp)
        self.current = self._lp + self._white * n[9:]
        return self.current


class RealisticSim:
    """`VehicleSim` behind the realism model; the same command / advance / state interface."""

    def __init__(self, sim: VehicleSim, model: RealismModel, tick_s: float, seed: int) -> None:
        self.inner = sim
        self.model = model
        self.tick_s = float(tick_s)
        self._att = _Shaper(model.attitude, tick_s, wrap_last=True)
        self._rate = _Shaper(model.rates, tick_s, wrap_last=False)
        self._error = EstimateError(model.estimate, tick_s, seed)
        self._pos_lag_s = np.array(model.estimate["pos_m"].lag_s, dtype=float)
        self._pos_accel_s2 = np.array(model.estimate["pos_m"].accel_s2, dtype=float)
        smooth = model.estimate["pos_m"].accel_smooth_s
        self._k_acc = (0.0 if not self._pos_accel_s2.any() else
                       1.0 if smooth <= 0.0 else 1.0 - math.exp(-self.tick_s / smooth))
        self._acc_f = np.zeros(3)  # the true acceleration as the accel_s2 term sees it (ENU)
        self._vel_noise = bool(sim.noise_std.get("vel_m_s"))
        self._kind = "off"
        self._target = np.zeros(3)
        self._thrust_cmd_n = 0.0
        self._thrust_n = 0.0
        self._cached: tuple[float, VehicleState] | None = None

    # --- the VehicleSim interface the autopilot uses -------------------------------------------
    @property
    def vehicle(self):
        return self.inner.vehicle

    @property
    def profile(self):
        return self.inner.profile

    @property
    def t_s(self) -> float:
        return self.inner.t_s

    @property
    def dt_s(self) -> float:
        return self.inner.dt_s

    def reset(self, pos_enu_m=(0.0, 0.0, 0.0), yaw_rad: float = 0.0) -> None:
        self.inner.reset(pos_enu_m, yaw_rad)
        self._kind = "off"
        self._thrust_n = 0.0
        self._cached = None

    def _enter(self, kind: str) -> None:
        if kind == self._kind:
            return
        st = self.inner.state(noisy=False)
        if kind == "attitude":
            self._att.reset(st.euler_rad)
        elif kind == "rates":
            self._rate.reset(st.body_rates_flu_rad_s)
        if self._kind not in ("attitude", "rates"):
            self._thrust_n = float(st.thrust_n)  # the motors run at what they ran at
        self._kind = kind

    def command_attitude(self, roll_rad: float, pitch_rad: float, yaw_rad: float,
                         thrust_n: float) -> None:
        vals = (roll_rad, pitch_rad, yaw_rad, thrust_n)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"command has non-finite values: {vals}")
        self._enter("attitude")
        self._target = np.array((roll_rad, pitch_rad, yaw_rad), dtype=float)
        self._thrust_cmd_n = max(0.0, float(thrust_n))

    def command_body_rates(self, rates_flu_rad_s, thrust_n: float) -> None:
        vals = (*(float(v) for v in rates_flu_rad_s), float(thrust_n))
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"command has non-finite values: {vals}")
        self._enter("rates")
        self._target = np.array(vals[:3])
        self._thrust_cmd_n = max(0.0, float(thrust_n))

    def command_position(self, *args, **kwargs) -> None:
        self._kind = "own"
        self.inner.command_position(*args, **kwargs)

    def set_position_gains(self, gains) -> None:
        self.inner.set_position_gains(gains)

    def command_torques(self, thrust_n: float, torque_n_m) -> None:
        self._kind = "own"
        self.inner.command_torques(thrust_n, torque_n_m)

    def set_disturbance(self, *args, **kwargs) -> None:
        """The plant's disturbance (`VehicleSim.set_disturbance`): the realism model shapes
        commands and estimates, not the physics."""
        self.inner.set_disturbance(*args, **kwargs)

    def command_motors_off(self) -> None:
        self._kind = "off"
        self._thrust_n = 0.0
        self.inner.command_motors_off()

    def advance(self, duration_s: float) -> None:
        """Advance in autopilot ticks: shape the held setpoint, step the physics, draw the error."""
        n = max(1, round(duration_s / self.tick_s)) if duration_s > 0.0 else 0
        a_m = self.model.motor_time_constant_s
        k_m = 1.0 if a_m <= 0.0 else 1.0 - math.exp(-self.tick_s / a_m)
        for _ in range(n):
            if self._kind in ("attitude", "rates"):
                self._thrust_n += (self._thrust_cmd_n - self._thrust_n) * k_m
                if self._kind == "attitude":
                    r, p, y = self._att.step(self._target)
                    self.inner.command_attitude(r, p, y, self._thrust_n)
                else:
                    self.inner.command_body_rates(self._rate.step(self._target), self._thrust_n)
            self.inner.advance(self.tick_s)
            self._error.step()
            if 0.0 < self._k_acc < 1.0:
                acc = self.inner.acceleration_enu_m_s2()
                self._acc_f += (acc - self._acc_f) * self._k_acc
        self._cached = None

    def state(self, noisy: bool = True) -> VehicleState:
        """The true state (``noisy=False``) or what the autopilot's estimator reports."""
        st = self.inner.state(noisy=noisy)
        if not noisy:
            return st
        if self._cached is not None and self._cached[0] == st.t_s:
            return self._cached[1]
        e = self._error.current
        yaw = float(st.euler_rad[2])
        c, s = math.cos(yaw), math.sin(yaw)

        def heading_to_enu(v: np.ndarray) -> np.ndarray:  # (forward, left, up) -> ENU
            return np.array((c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]))

        pos_err = e[0:3]
        if self._pos_lag_s.any():  # the truth lag_s ago: truth - lag_s * true velocity
            v = (self.inner.state(noisy=False).vel_enu_m_s if self._vel_noise  # not --noise's
                 else st.vel_enu_m_s)
            pos_err = pos_err - self._pos_lag_s * np.array((c * v[0] + s * v[1],
                                                            -s * v[0] + c * v[1], v[2]))
        if self._pos_accel_s2.any():  # + accel_s2 * true acceleration (low-passed)
            a = st.acc_enu_m_s2 if self._k_acc >= 1.0 else self._acc_f
            pos_err = pos_err + self._pos_accel_s2 * np.array((c * a[0] + s * a[1],
                                                               -s * a[0] + c * a[1], a[2]))
        est = replace(st, pos_enu_m=st.pos_enu_m + heading_to_enu(pos_err),
                      vel_enu_m_s=st.vel_enu_m_s + heading_to_enu(e[3:6]),
                      euler_rad=st.euler_rad + e[6:9])
        self._cached = (st.t_s, est)
        return est
