"""The converter of Eq. 30-32 (corrected, docs/control-law.md): virtual accelerations → u1, φd, θd.

Given the outer loop's acceleration command (ux, uy, uz) [m/s²] in ENU and the yaw ψ:

    u1 = m0 sqrt(ux² + uy² + (uz + g)²)
    φd = asin( sat( m0 (ux sinψ − uy cosψ) / u1 ) )
    θd = atan2( ux cosψ + uy sinψ, uz + g )

With these, Eq. 8's translational part at mass m0 reproduces (ux, uy, uz) exactly.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def clip_acceleration(ux, uy, uz, uxy_max, uz_min, uz_max):
    """Apply the converter's input limits; returns (ux, uy, uz, saturated)."""
    cx = min(max(ux, -uxy_max), uxy_max)
    cy = min(max(uy, -uxy_max), uxy_max)
    cz = min(max(uz, uz_min), uz_max)
    saturated = (cx != ux) or (cy != uy) or (cz != uz)
    return cx, cy, cz, saturated


@njit(cache=True)
def convert(ux, uy, uz, psi, m0, g, tilt_max):
    """(u1 [N], φd [rad], θd [rad], tilt_saturated) for the acceleration command (ux, uy, uz)."""
    az = uz + g
    if az < 1e-3:          # docs/control-law.md: keep uz + g > 0 (the limits already do; this guards misuse)
        az = 1e-3
    u1 = m0 * math.sqrt(ux * ux + uy * uy + az * az)
    sin_phi = m0 * (ux * math.sin(psi) - uy * math.cos(psi)) / u1
    sin_phi = min(max(sin_phi, -1.0), 1.0)
    phi_d = math.asin(sin_phi)
    theta_d = math.atan2(ux * math.cos(psi) + uy * math.sin(psi), az)
    sat = False
    if abs(phi_d) > tilt_max:
        phi_d = math.copysign(tilt_max, phi_d)
        sat = True
    if abs(theta_d) > tilt_max:
        theta_d = math.copysign(tilt_max, theta_d)
        sat = True
    return u1, phi_d, theta_d, sat
