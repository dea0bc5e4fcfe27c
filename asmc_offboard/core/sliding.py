"""One scalar integral sliding-surface channel, shared by every axis (SPEC §3).

    s = ė + k1 e + k2 ∫e
    U = −Γ̂ − Ĉ tanh(s / Φ) − C2 s              (ASMC)
    U = −Γ̂ − C1 sgn(s) − C2 s                  (the paper's benchmark)
    dΓ̂/dt = s / γ, projected to |Γ̂| ≤ Γmax
    Ĉ: the adaptive switching gain of Eq. 26-28 as SPEC §3 reads it.

The channel state is three slots of the controller state array: (∫e, Γ̂, Ĉ).
"""

from __future__ import annotations

import math

from numba import njit

from asmc_offboard.core.layout import (
    CH_ALPHA,
    CH_BND,
    CH_C0,
    CH_C1,
    CH_C2,
    CH_CMAX,
    CH_EPS,
    CH_GAMMA,
    CH_GMAX,
    CH_K1,
    CH_K2,
    CH_PHIDN,
    CH_PHIUP,
)

C_HAT_RATE_LIMIT = 50.0   # SPEC §3: |dĈ/dt| is clipped to 50 per second
SIGMA_FLOOR = 1e-3        # SPEC §3: σ = max(|s|, 1e-3)


@njit(cache=True)
def c_hat_rate(s, c_hat, alpha, eps, phi_up, phi_down, q):
    """dĈ/dt of Eq. 26-28 (before the ±50 clip)."""
    abs_s = abs(s)
    delta = math.tanh(abs_s - eps)
    phi = phi_up if delta > 0.0 else phi_down
    if c_hat > 0.0:
        sigma = max(abs_s, SIGMA_FLOOR)
        return phi * (sigma / alpha) ** (q * delta) * delta
    return phi * abs_s / alpha


@njit(cache=True)
def adapt_c_hat(s, c_hat, g, q, dt):
    """Ĉ[k+1] = clip(Ĉ[k] + Ts · clip(dĈ/dt, ±50), 0, Ĉmax)."""
    rate = c_hat_rate(s, c_hat, g[CH_ALPHA], g[CH_EPS], g[CH_PHIUP], g[CH_PHIDN], q)
    rate = min(max(rate, -C_HAT_RATE_LIMIT), C_HAT_RATE_LIMIT)
    return min(max(c_hat + dt * rate, 0.0), g[CH_CMAX])


@njit(cache=True)
def surface(e, e_dot, integral, g):
    """s = ė + k1 e + k2 ∫e."""
    return e_dot + g[CH_K1] * e + g[CH_K2] * integral


@njit(cache=True)
def init_channel(st, j, e, e_dot, g, zero_surface):
    """Reset channel j: Ĉ = Ĉ(0), Γ̂ = 0, and ∫e so that s(0) = 0 when `zero_surface`."""
    base = 3 * j
    if zero_surface and g[CH_K2] > 0.0:
        st[base] = -(e_dot + g[CH_K1] * e) / g[CH_K2]
    else:
        st[base] = 0.0
    st[base + 1] = 0.0
    st[base + 2] = g[CH_C0]


@njit(cache=True)
def channel_step(st, j, e, e_dot, g, q, benchmark, freeze, dt):
    """Evaluate channel j at (e, ė) and advance its state by dt.

    Returns (s, U). `benchmark` selects the constant-gain sign(s) law. `freeze` holds ∫e and Γ̂
    (anti-windup while the command downstream is saturated); Ĉ still adapts within its bounds.
    """
    base = 3 * j
    s = surface(e, e_dot, st[base], g)
    gamma_hat = st[base + 1]
    if benchmark:
        sw = g[CH_C1] * (1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0))
    else:
        sw = st[base + 2] * math.tanh(s / g[CH_BND])
    u = -gamma_hat - sw - g[CH_C2] * s
    if not freeze:
        st[base] += e * dt
        gm = g[CH_GMAX]
        st[base + 1] = min(max(gamma_hat + dt * s / g[CH_GAMMA], -gm), gm)
    if not benchmark:
        st[base + 2] = adapt_c_hat(s, st[base + 2], g, q, dt)
    return s, u
