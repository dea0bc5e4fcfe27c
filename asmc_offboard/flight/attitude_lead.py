"""Lead for the autopilot's attitude loop at the `attitude` level (docs/control-law.md).

At the attitude level the autopilot, not the companion, closes the attitude loop, and on both
real autopilots that loop answers a step of the attitude setpoint as a first-order lag:

    PX4:        ω_sp = MC_ROLL_P · (φ_sp − φ)        →  τ = 1 / MC_ROLL_P   (0.154 s by default)
    ArduPilot:  the target is shaped with ATC_INPUT_TC  →  τ = ATC_INPUT_TC   (0.15 s by default)

(measured in closed loop on both SITLs: 160-200 ms from command to attitude). That lag sits inside
the outer position loop and limits how much gain it can carry: it is what turned the adaptive
gain Ĉ into a 1.5 Hz roll oscillation on PX4. Sending

    φ_sp = φ_f + τ φ̇_f

where (φ_f, φ̇_f) is the commanded angle through a critically damped second-order filter
(ω_f rad/s), makes a first-order loop with time constant τ follow the filtered command itself:
τ φ̇ + φ = τ φ̇_f + φ_f has the solution φ = φ_f. The filter bounds how much of the command's
noise the derivative amplifies (at most τ ω_f times, above 1/τ).

Pure math, no I/O: `AttitudeLead.update(angles, dt)` per control cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class AttitudeLead:
    """Lead compensation of (roll, pitch) setpoints for a first-order attitude loop.

    time_constant_s: τ per axis (roll, pitch) [s]; 0 disables that axis.
    filter_omega_rad_s: ω_f of the derivative filter. tilt_max_rad: clip of the output.
    """

    time_constant_s: tuple[float, float]
    filter_omega_rad_s: float = 20.0
    tilt_max_rad: float = 0.6
    _x: np.ndarray = field(default_factory=lambda: np.zeros(2))
    _v: np.ndarray = field(default_factory=lambda: np.zeros(2))
    _started: bool = False

    def __post_init__(self) -> None:
        tau = tuple(float(t) for t in self.time_constant_s)
        if len(tau) != 2 or not all(math.isfinite(t) and 0.0 <= t <= 1.0 for t in tau):
            raise ValueError(f"time_constant_s = {self.time_constant_s!r}; allowed two numbers "
                             "in [0, 1] s")
        if not (math.isfinite(self.filter_omega_rad_s) and 0.0 < self.filter_omega_rad_s <= 200):
            raise ValueError(f"filter_omega_rad_s = {self.filter_omega_rad_s!r}; allowed (0, 200]")
        self.time_constant_s = tau  # type: ignore[assignment]

    def reset(self) -> None:
        self._started = False

    def update(self, roll_rad: float, pitch_rad: float, dt_s: float) -> tuple[float, float]:
        """The lead setpoint (roll, pitch) [rad] for the commanded (roll, pitch) this cycle."""
        u = np.array([roll_rad, pitch_rad], dtype=float)
        if not self._started:
            self._x[:] = u
            self._v[:] = 0.0
            self._started = True
        else:
            # exact discretisation of x'' = w^2 (u - x) - 2 w x' over dt (u held): stable at any dt
            self._x, self._v = _critically_damped_step(self._x, self._v, u,
                                                       self.filter_omega_rad_s, dt_s)
        out = self._x + np.asarray(self.time_constant_s) * self._v
        lim = self.tilt_max_rad
        return (float(min(max(out[0], -lim), lim)), float(min(max(out[1], -lim), lim)))


def _critically_damped_step(x: np.ndarray, v: np.ndarray, u: np.ndarray, w: float,
                            dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Advance x'' + 2 w x' + w² x = w² u by dt with u constant (closed form)."""
    e0 = x - u
    c1 = e0
    c2 = v + w * e0
    decay = math.exp(-w * dt)
    e = (c1 + c2 * dt) * decay
    v_new = (c2 - w * (c1 + c2 * dt)) * decay
    return u + e, v_new
