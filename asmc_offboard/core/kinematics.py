"""Z-Y-X Euler-angle rates <-> body rates (FLU): the kinematics both the vehicle (the mock's
kernel) and the offboard controller's rates level use, so neither imports the other."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def body_to_euler_rates(eul, p, q, r):
    """Z-Y-X Euler-angle rates (φ̇, θ̇, ψ̇) from body rates (p, q, r), FLU."""
    phi, theta = eul[0], eul[1]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth = math.cos(theta)
    if abs(cth) < 1e-6:
        cth = math.copysign(1e-6, cth)
    tth = math.sin(theta) / cth
    return (p + (q * sphi + r * cphi) * tth, q * cphi - r * sphi, (q * sphi + r * cphi) / cth)


@njit(cache=True)
def euler_to_body_rates(eul, dphi, dtheta, dpsi):
    """Body rates (p, q, r), FLU, from Z-Y-X Euler-angle rates."""
    phi, theta = eul[0], eul[1]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    return (dphi - dpsi * sth, dtheta * cphi + dpsi * cth * sphi,
            -dtheta * sphi + dpsi * cth * cphi)
