"""Reference trajectories r(t) = (position, velocity, acceleration, yaw, yaw rate, yaw accel).

Compiled so the batch simulator can evaluate them in its loop; also callable from Python
(see `asmc_offboard.control.trajectories` for the typed wrappers missions use). ENU, metres, seconds.

Parameter vector rp (NRP = 12), by kind:
- REF_SETPOINT: [kind, x, y, z, yaw]
- REF_HELIX:    [kind, cx, cy, z0, radius, omega, phase, climb, yaw]   (rising circle / circle / helix)
- REF_FIGURE8:  [kind, cx, cy, z, ax, ay, omega, yaw]                 (x = ax sin ωt, y = ay sin 2ωt / 2)
- REF_LINE:     [kind, x0, y0, z0, vx, vy, vz, yaw]
"""

from __future__ import annotations

import math

from numba import njit

from asmc_offboard.core.layout import REF_FIGURE8, REF_HELIX, REF_LINE, REF_SETPOINT


@njit(cache=True)
def reference_at(rp, t, out):
    """Fill out (12) with r(t) for the parameter vector rp."""
    for i in range(12):
        out[i] = 0.0
    kind = int(rp[0])
    if kind == REF_SETPOINT:
        out[0], out[1], out[2] = rp[1], rp[2], rp[3]
        out[9] = rp[4]
    elif kind == REF_HELIX:
        cx, cy, z0, r, w, ph, climb = rp[1], rp[2], rp[3], rp[4], rp[5], rp[6], rp[7]
        a = w * t + ph
        ca, sa = math.cos(a), math.sin(a)
        out[0] = cx + r * ca
        out[1] = cy + r * sa
        out[2] = z0 + climb * t
        out[3] = -r * w * sa
        out[4] = r * w * ca
        out[5] = climb
        out[6] = -r * w * w * ca
        out[7] = -r * w * w * sa
        out[9] = rp[8]
    elif kind == REF_FIGURE8:
        cx, cy, z, ax, ay, w = rp[1], rp[2], rp[3], rp[4], rp[5], rp[6]
        out[0] = cx + ax * math.sin(w * t)
        out[1] = cy + 0.5 * ay * math.sin(2.0 * w * t)
        out[2] = z
        out[3] = ax * w * math.cos(w * t)
        out[4] = ay * w * math.cos(2.0 * w * t)
        out[6] = -ax * w * w * math.sin(w * t)
        out[7] = -2.0 * ay * w * w * math.sin(2.0 * w * t)
        out[9] = rp[7]
    elif kind == REF_LINE:
        for j in range(3):
            out[j] = rp[1 + j] + rp[4 + j] * t
            out[3 + j] = rp[4 + j]
        out[9] = rp[7]
