"""The `rates` command level: inner-ASMC torque -> body-rate setpoint for the autopilot's rate loop.

PX4 >= 1.14 accepts nothing below body rates + thrust over MAVLink (docs/mavlink.md), so at the `rates`
level the companion runs both ASMC loops and turns the inner loop's torque command into a rate
setpoint. The conversion has two steps:

1. Torque -> Euler-angle acceleration, by the model the inner ASMC was designed on (docs/model.md):

       φ̈* = a1 θ̇ψ̇ + u2/Ix      θ̈* = a3 φ̇ψ̇ + u3/Iy      ψ̈* = a5 φ̇θ̇ + u4/Iz

   (the gyroscopic Jr·Ωd terms are dropped: the companion does not know the rotor speeds, and
   Jr/Ix ≈ 0.008 makes them negligible against the torque term).

2. Acceleration -> rate setpoint, by modelling the autopilot's rate loop as first order with time
   constant τ per axis (a proportional rate loop ω̇ = (ω_sp − ω)/τ):

       η̇_sp = η̇ + τ ⊙ η̈*          ω_sp = W(η) η̇_sp

   where η̇ are the measured Euler rates and W(η) maps Z-Y-X Euler rates to FLU body rates. If the
   rate loop really is that first-order lag, the vehicle's Euler acceleration equals η̈*, i.e. the
   torque the inner ASMC asked for; any mismatch of τ or of the rate loop's shape is a matched
   uncertainty that the inner loop's adaptive terms (Γ̂, Ĉ) absorb. Ideally τ = 1 / (rate-loop
   P gain): 0.05, 0.05, 0.1 s on the mock (configs/controller.yaml pid.rate_p = 20, 20, 10 1/s).
   The measured rate re-enters the setpoint with gain 1 − τ (k1 + C2 + Ĉ/Φ), negative for the
   inner gains, and the loop only closes every sample (20 ms at 50 Hz) plus the link's delay: at
   τ = 1/P this limit-cycled on the ArduPilot mock at 50 Hz once Ĉ had grown. configs/offboard.yaml
   therefore assumes 0.6 × 1/P (0.03, 0.03, 0.06 s), which lowers that loop gain; the resulting
   under-actuation is again absorbed by the adaptive terms. Rate setpoints are clipped to
   rate_max_rad_s.

Pure math: no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asmc_offboard.core.kinematics import body_to_euler_rates, euler_to_body_rates


@dataclass(frozen=True)
class RateModel:
    """What the conversion needs: inertia (FLU principal, kg m²), rate-loop lags and rate limits."""

    inertia_kg_m2: tuple[float, float, float]
    time_constant_s: tuple[float, float, float]
    rate_max_rad_s: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name in ("inertia_kg_m2", "time_constant_s", "rate_max_rad_s"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v):
                raise ValueError(f"{name} = {v!r}; allowed three positive numbers")


def euler_rates_from_body(euler_rad, body_rates_flu_rad_s) -> np.ndarray:
    """Z-Y-X Euler-angle rates (φ̇, θ̇, ψ̇) from FLU body rates (p, q, r): the core's map."""
    eul = np.asarray(euler_rad, dtype=float)
    p, q, r = (float(v) for v in body_rates_flu_rad_s)
    return np.array(body_to_euler_rates(eul, p, q, r))


def body_rates_from_euler(euler_rad, euler_rates_rad_s) -> np.ndarray:
    """FLU body rates (p, q, r) from Z-Y-X Euler-angle rates, ω = W(η) η̇: the core's map."""
    eul = np.asarray(euler_rad, dtype=float)
    dphi, dtheta, dpsi = (float(v) for v in euler_rates_rad_s)
    return np.array(euler_to_body_rates(eul, dphi, dtheta, dpsi))


def euler_acceleration_from_torque(model: RateModel, torque_n_m, euler_rates_rad_s) -> np.ndarray:
    """Step 1: η̈* from the inner loop's torques (u2, u3, u4) [N m] and the measured η̇."""
    ix, iy, iz = model.inertia_kg_m2
    dphi, dtheta, dpsi = (float(v) for v in euler_rates_rad_s)
    a1, a3, a5 = (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz
    u2, u3, u4 = (float(v) for v in torque_n_m)
    return np.array([a1 * dtheta * dpsi + u2 / ix, a3 * dphi * dpsi + u3 / iy,
                     a5 * dphi * dtheta + u4 / iz])


def torque_to_body_rates(model: RateModel, torque_n_m, euler_rad,
                         euler_rates_rad_s) -> np.ndarray:
    """Body-rate setpoint (p, q, r) FLU [rad/s] that makes a first-order rate loop deliver the
    torque's Euler acceleration (module docstring, steps 1-2), clipped to rate_max_rad_s."""
    acc = euler_acceleration_from_torque(model, torque_n_m, euler_rates_rad_s)
    tau = np.asarray(model.time_constant_s)
    rates_sp = body_rates_from_euler(euler_rad, np.asarray(euler_rates_rad_s) + tau * acc)
    lim = np.asarray(model.rate_max_rad_s)
    return np.clip(rates_sp, -lim, lim)
