"""Second-order command filter giving φd, θd, ψd their first and second derivatives (docs/control-law.md).

    ẍf = ωf² (x_cmd − xf) − 2 ζ ωf ẋf

Integrated with semi-implicit Euler at the control period (ωf·dt = 0.04 at 1 kHz).
The filter state is (xf, ẋf) per axis in the controller state array.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def filter_reset(st, base, value):
    st[base] = value
    st[base + 1] = 0.0


@njit(cache=True)
def filter_step(st, base, command, omega, zeta, dt):
    """Advance one axis; returns (xf, ẋf, ẍf) after the step."""
    xf = st[base]
    vf = st[base + 1]
    acc = omega * omega * (command - xf) - 2.0 * zeta * omega * vf
    vf += acc * dt
    xf += vf * dt
    st[base] = xf
    st[base + 1] = vf
    return xf, vf, acc
