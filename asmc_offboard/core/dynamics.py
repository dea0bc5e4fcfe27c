"""The quadcopter model of Eq. 8-10 (docs/model.md): rotor mixing, Euler-angle rigid body, RK4.

World ENU (z up), body FLU, Z-Y-X Euler angles (φ roll, θ pitch, ψ yaw). The state holds Euler
angles and Euler-angle rates, as Eq. 8 does. Inputs are the collective thrust u1 [N] and the
torques u2, u3, u4 [N m]; Ωd [rad/s] is the rotors' signed speed sum of the gyroscopic term.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from asmc_offboard.core.layout import (
    PR_DIST,
    PR_M0,
    PR_M1,
    PR_T0,
    PR_T1,
    VP_B,
    VP_D,
    VP_G,
    VP_IX,
    VP_IY,
    VP_IZ,
    VP_JR,
    VP_KDV,
    VP_L,
    VP_LIMITS,
    VP_WMAX,
    X_EUL,
    X_EUL_RATE,
    X_POS,
    X_VEL,
)


@njit(cache=True)
def mix_to_rotor_sq(u1, u2, u3, u4, l, b, d, out):
    """Inverse of Eq. 9: rotor speeds squared Ω_i² [rad²/s²] that produce (u1, u2, u3, u4)."""
    t = u1 / (4.0 * b)
    r = u2 / (2.0 * l * b)
    p = u3 / (2.0 * l * b)
    y = u4 / (4.0 * d)
    out[0] = t - p - y
    out[1] = t - r + y
    out[2] = t + p - y
    out[3] = t + r + y


@njit(cache=True)
def rotor_sq_to_inputs(w, l, b, d, out):
    """Eq. 9: (u1, u2, u3, u4) from rotor speeds squared w = Ω²."""
    out[0] = b * (w[0] + w[1] + w[2] + w[3])
    out[1] = l * b * (w[3] - w[1])
    out[2] = l * b * (w[2] - w[0])
    out[3] = d * (w[1] + w[3] - w[0] - w[2])


@njit(cache=True)
def omega_d_of(w):
    """Eq. 10: Ωd = −Ω1 + Ω2 − Ω3 + Ω4 from rotor speeds squared (negative entries read as 0)."""
    s = 0.0
    for i in range(4):
        om = math.sqrt(w[i]) if w[i] > 0.0 else 0.0
        s += om if (i % 2 == 1) else -om
    return s


@njit(cache=True)
def limited_rotor_sq(u1, u2, u3, u4, l, b, d, wmax, out):
    """Rotor speeds squared within [0, Ωmax²], yaw given the lowest priority.

    First thrust, roll and pitch are mixed with no yaw and clipped; then the largest yaw
    share that keeps every rotor inside its limits is added (Eq. 9: yaw adds +y to rotors 2, 4
    and −y to rotors 1, 3).
    """
    mix_to_rotor_sq(u1, u2, u3, 0.0, l, b, d, out)
    for i in range(4):
        out[i] = min(max(out[i], 0.0), wmax)
    y = u4 / (4.0 * d)
    lo = -1e300
    hi = 1e300
    for i in range(4):
        if i % 2 == 1:      # rotors 2 and 4: w + y in [0, wmax]
            lo = max(lo, -out[i])
            hi = min(hi, wmax - out[i])
        else:               # rotors 1 and 3: w - y in [0, wmax]
            lo = max(lo, out[i] - wmax)
            hi = min(hi, out[i])
    y = min(max(y, lo), hi)
    for i in range(4):
        out[i] += y if (i % 2 == 1) else -y


@njit(cache=True)
def actuate(u, vp, w, u_act):
    """What the rotors deliver for the command u: fills rotor speeds² w and the applied inputs.

    Returns Ωd. With ideal actuators (rotor limits off) the command is applied exactly.
    """
    if vp[VP_LIMITS] > 0.5:
        limited_rotor_sq(u[0], u[1], u[2], u[3], vp[VP_L], vp[VP_B], vp[VP_D],
                         vp[VP_WMAX] * vp[VP_WMAX], w)
        rotor_sq_to_inputs(w, vp[VP_L], vp[VP_B], vp[VP_D], u_act)
    else:
        mix_to_rotor_sq(u[0], u[1], u[2], u[3], vp[VP_L], vp[VP_B], vp[VP_D], w)
        for i in range(4):
            u_act[i] = u[i]
    return omega_d_of(w)


@njit(cache=True)
def plant_mass(pr, t):
    """Plant mass [kg] at time t: pr[M0] until T0, linear to pr[M1] at T1, then pr[M1]."""
    if t <= pr[PR_T0]:
        return pr[PR_M0]
    if t >= pr[PR_T1]:
        return pr[PR_M1]
    f = (t - pr[PR_T0]) / (pr[PR_T1] - pr[PR_T0])
    return pr[PR_M0] + f * (pr[PR_M1] - pr[PR_M0])


@njit(cache=True)
def disturbance(pr, t, out):
    """Disturbance accelerations μ (x, y, z [m/s²], φ, θ, ψ [rad/s²]) at time t."""
    for j in range(6):
        k = PR_DIST + 6 * j
        v = pr[k] * math.sin(pr[k + 1] * t + pr[k + 2]) + pr[k + 3]
        if t >= pr[k + 5]:
            v += pr[k + 4]
        out[j] = v


@njit(cache=True)
def derivative(x, u, omega_d, mass, mu, vp, dx):
    """Eq. 8: time derivative of the state x for inputs u, true mass and disturbance μ."""
    phi, theta, psi = x[X_EUL], x[X_EUL + 1], x[X_EUL + 2]
    dphi, dtheta, dpsi = x[X_EUL_RATE], x[X_EUL_RATE + 1], x[X_EUL_RATE + 2]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    ix, iy, iz, jr = vp[VP_IX], vp[VP_IY], vp[VP_IZ], vp[VP_JR]
    a_t = u[0] / mass
    kdv = vp[VP_KDV]  # linear drag (0 in Eq. 8; the mock's realism model sets it)
    dx[X_POS] = x[X_VEL]
    dx[X_POS + 1] = x[X_VEL + 1]
    dx[X_POS + 2] = x[X_VEL + 2]
    dx[X_VEL] = (cphi * sth * cpsi + sphi * spsi) * a_t + mu[0] - kdv * x[X_VEL]
    dx[X_VEL + 1] = (cphi * sth * spsi - sphi * cpsi) * a_t + mu[1] - kdv * x[X_VEL + 1]
    dx[X_VEL + 2] = -vp[VP_G] + cphi * cth * a_t + mu[2] - kdv * x[X_VEL + 2]
    dx[X_EUL] = dphi
    dx[X_EUL + 1] = dtheta
    dx[X_EUL + 2] = dpsi
    dx[X_EUL_RATE] = (iy - iz) / ix * dtheta * dpsi + jr / ix * dtheta * omega_d + u[1] / ix + mu[3]
    dx[X_EUL_RATE + 1] = (iz - ix) / iy * dphi * dpsi + jr / iy * dphi * omega_d + u[2] / iy + mu[4]
    dx[X_EUL_RATE + 2] = (ix - iy) / iz * dphi * dtheta + u[3] / iz + mu[5]


@njit(cache=True)
def rk4_step(x, u, omega_d, vp, pr, t, h, work):
    """Advance x in place by one RK4 step of length h [s] with u held (zero-order hold).

    The mass schedule and disturbance are evaluated at t, t + h/2 and t + h. `work` is a
    (6, 12) scratch array so that the hot loop allocates nothing.
    """
    k1, k2, k3, k4, tmp, mu = work[0], work[1], work[2], work[3], work[4], work[5]
    disturbance(pr, t, mu)
    derivative(x, u, omega_d, plant_mass(pr, t), mu, vp, k1)
    disturbance(pr, t + 0.5 * h, mu)
    m_half = plant_mass(pr, t + 0.5 * h)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * h * k1[i]
    derivative(tmp, u, omega_d, m_half, mu, vp, k2)
    for i in range(12):
        tmp[i] = x[i] + 0.5 * h * k2[i]
    derivative(tmp, u, omega_d, m_half, mu, vp, k3)
    disturbance(pr, t + h, mu)
    for i in range(12):
        tmp[i] = x[i] + h * k3[i]
    derivative(tmp, u, omega_d, plant_mass(pr, t + h), mu, vp, k4)
    for i in range(12):
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def ground_contact(x, u_act, mass, g):
    """Keep the vehicle on or above the ground plane z = 0; returns True while resting on it.

    Not part of Eq. 8: the mock vehicle needs to sit, take off and land. Resting means the
    thrust's vertical share cannot carry the weight; the ground then holds the vehicle level.
    """
    if x[X_POS + 2] > 0.0:
        return False
    lift = math.cos(x[X_EUL]) * math.cos(x[X_EUL + 1]) * u_act[0] / mass
    x[X_POS + 2] = 0.0
    if x[X_VEL + 2] < 0.0:
        x[X_VEL + 2] = 0.0
    if lift <= g:
        x[X_VEL] = 0.0
        x[X_VEL + 1] = 0.0
        x[X_VEL + 2] = 0.0
        x[X_EUL] = 0.0
        x[X_EUL + 1] = 0.0
        x[X_EUL_RATE] = 0.0
        x[X_EUL_RATE + 1] = 0.0
        x[X_EUL_RATE + 2] = 0.0
        return True
    return False


def new_work() -> np.ndarray:
    """Scratch space for `rk4_step`."""
    return np.zeros((6, 12))


__all__ = [
    "mix_to_rotor_sq", "rotor_sq_to_inputs", "omega_d_of", "limited_rotor_sq", "actuate",
    "plant_mass", "disturbance", "derivative", "rk4_step", "ground_contact", "new_work",
]
