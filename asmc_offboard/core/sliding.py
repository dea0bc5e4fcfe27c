"""One scalar integral sliding-surface channel, shared by every axis (docs/control-law.md).

    s = ė + k1 e + k2 ∫e
    U = −Γ̂ − Ĉ tanh(s / Φ) − C2 s              (ASMC)
    U = −Γ̂ − C1 sgn(s) − C2 s                  (the paper's benchmark)
    dΓ̂/dt = s / γ, projected to |Γ̂| ≤ Γmax
    Ĉ: the adaptive switching gain of Eq. 26-28 (docs/control-law.md), optionally noise-robust.

The channel state is three slots of the controller state array, (∫e, Γ̂, Ĉ), plus two slots of the
adaptation's memory at CS_ADAPT, (s_f, v).

Noise-robust adaptation (the project's departure from the paper; docs/control-law.md). The paper's
law raises Ĉ whenever |s| > ε. On a real autopilot |s| never falls below a floor set by estimate
noise and attitude-loop lag, so Ĉ only ever rises, and the extra gain Ĉ/Φ destabilises the loop.
Three per-channel terms, each off at 0, feed the same Eq. 26-28 law:

    s_f  = s low-passed with time constant τ_f            (adapt on the persistent part of s)
    v    = mean square of (s − s_f), averaged over NOISE_AVG_S (the noise and oscillation of s)
    ε'   = max(ε, κ √v)                                      (the dead zone grows with the noise)
    dĈ/dt = law(s_f, ε') − λ (Ĉ − Ĉ(0))                      (leakage: bounded under any |s|)

With no noise s_f ≈ s, v ≈ 0 and λ small, so the law is the paper's for slow disturbances.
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
    CH_LEAK,
    CH_NOISEK,
    CH_PHIDN,
    CH_PHIUP,
    CH_SFTAU,
    CS_ADAPT,
)

C_HAT_RATE_LIMIT = 50.0   # docs/control-law.md: |dĈ/dt| is clipped to 50 per second
SIGMA_FLOOR = 1e-3        # docs/control-law.md: σ = max(|s|, 1e-3)
NOISE_AVG_S = 2.0         # averaging time of the mean square of s − s_f (noise-robust law)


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
    """Ĉ[k+1] = clip(Ĉ[k] + Ts · clip(dĈ/dt, ±50), 0, Ĉmax): the paper's law."""
    rate = c_hat_rate(s, c_hat, g[CH_ALPHA], g[CH_EPS], g[CH_PHIUP], g[CH_PHIDN], q)
    rate = min(max(rate, -C_HAT_RATE_LIMIT), C_HAT_RATE_LIMIT)
    return min(max(c_hat + dt * rate, 0.0), g[CH_CMAX])


@njit(cache=True)
def adapt_c_hat_robust(st, j, s, c_hat, g, q, dt):
    """The noise-robust law (module docstring): updates (s_f, v) of channel j, returns Ĉ[k+1]."""
    a = CS_ADAPT + 2 * j
    tau = g[CH_SFTAU]
    if tau > 0.0:
        st[a] += dt / (tau + dt) * (s - st[a])
        s_f = st[a]
        hf = s - s_f
        st[a + 1] += dt / (NOISE_AVG_S + dt) * (hf * hf - st[a + 1])
    else:
        s_f = s
        st[a] = s
    eps = max(g[CH_EPS], g[CH_NOISEK] * math.sqrt(max(st[a + 1], 0.0)))
    rate = c_hat_rate(s_f, c_hat, g[CH_ALPHA], eps, g[CH_PHIUP], g[CH_PHIDN], q)
    rate -= g[CH_LEAK] * (c_hat - g[CH_C0])
    rate = min(max(rate, -C_HAT_RATE_LIMIT), C_HAT_RATE_LIMIT)
    return min(max(c_hat + dt * rate, 0.0), g[CH_CMAX])


@njit(cache=True)
def is_robust(g):
    """True when any noise-robust term is configured (else the paper's law runs unchanged)."""
    return g[CH_SFTAU] > 0.0 or g[CH_NOISEK] > 0.0 or g[CH_LEAK] > 0.0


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
    st[CS_ADAPT + 2 * j] = 0.0
    st[CS_ADAPT + 2 * j + 1] = 0.0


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
        if is_robust(g):
            st[base + 2] = adapt_c_hat_robust(st, j, s, st[base + 2], g, q, dt)
        else:
            st[base + 2] = adapt_c_hat(s, st[base + 2], g, q, dt)
    return s, u
