"""A vehicle with its own attitude/rate loops, advanced with a held command (for the mock).

Command kinds (cmd vector, ENU/FLU, SI):
- CMD_OFF:      motors stopped.
- CMD_ATTITUDE: (φd, θd, ψd [rad], u1 [N]); the selected inner loop (ASMC or PID) tracks it.
- CMD_RATES:    (p, q, r body FLU [rad/s], u1 [N]); the rate loop tracks it.
- CMD_POSITION: (pos 3, vel 3, acc 3, ψd): the PX4-style position cascade → attitude loop.
- CMD_TORQUE:   (u1 [N], u2, u3, u4 [N m]) applied as given (an external inner loop).
"""

from __future__ import annotations

import math

from numba import njit

from asmc_offboard.core.converter import convert
from asmc_offboard.core.dynamics import (
    actuate,
    derivative,
    disturbance,
    ground_contact,
    plant_mass,
    rk4_step,
)
from asmc_offboard.core.kinematics import body_to_euler_rates
from asmc_offboard.core.layout import CP_G, CP_M0, CP_TILT, CS_INIT, CS_UACC, VP_G, X_EUL
from asmc_offboard.core.loops import attitude_loop, finish_command, pid_outer, rate_loop

CMD_OFF, CMD_ATTITUDE, CMD_RATES, CMD_POSITION, CMD_TORQUE = 0, 1, 2, 3, 4


@njit(cache=True)
def vehicle_command(cmd_kind, cmd, inner_pid, x, cs, cp, chp, dt, u, w_ctrl, att):
    """One inner-loop update at the physics rate: fills u = (u1, u2, u3, u4)."""
    if cmd_kind == CMD_OFF:
        for i in range(4):
            u[i] = 0.0
        cs[CS_INIT] = 0.0
        return
    if cmd_kind == CMD_TORQUE:
        finish_command(cs, cp, cmd[0], cmd[1], cmd[2], cmd[3], w_ctrl, u)
        return
    first = cs[CS_INIT] < 0.5
    if cmd_kind == CMD_RATES:
        rate_sp = body_to_euler_rates(x[X_EUL:X_EUL + 3], cmd[0], cmd[1], cmd[2])
        u2, u3, u4 = rate_loop(cs, cp, x, rate_sp, first, dt)
        finish_command(cs, cp, cmd[3], u2, u3, u4, w_ctrl, u)
        return
    if cmd_kind == CMD_POSITION:
        ux, uy, uz = pid_outer(cs, cp, x, cmd, dt)
        cs[CS_UACC], cs[CS_UACC + 1], cs[CS_UACC + 2] = ux, uy, uz
        u1, phi_d, theta_d, _ = convert(ux, uy, uz, x[X_EUL + 2], cp[CP_M0], cp[CP_G],
                                        cp[CP_TILT])
        psi_d = cmd[9]
    else:
        phi_d, theta_d, psi_d, u1 = cmd[0], cmd[1], cmd[2], cmd[3]
    u2, u3, u4 = attitude_loop(cs, cp, chp, inner_pid, False, x, phi_d, theta_d, psi_d, first,
                               dt, att)
    finish_command(cs, cp, u1, u2, u3, u4, w_ctrl, u)


@njit(cache=True)
def vehicle_advance(x, cs, cp, chp, vp, pr, cmd_kind, cmd, inner_pid, t0, dt, n_steps, ground,
                    work, scratch, out):
    """Advance the vehicle n_steps of dt from time t0 with the command held.

    out (10): applied u1..u4, rotor speeds Ω1..Ω4 [rad/s], Ωd, on_ground flag. `work` is the
    (6, 12) RK4 scratch, `scratch` a (4, 12) array for the loops. Returns the final time.
    """
    u = scratch[0, 0:4]
    u_act = scratch[0, 4:8]
    w = scratch[1, 0:4]
    w_ctrl = scratch[1, 4:8]
    att = scratch[2, 0:9]
    t = t0
    on_ground = False
    omega_d = 0.0
    for _ in range(n_steps):
        vehicle_command(cmd_kind, cmd, inner_pid, x, cs, cp, chp, dt, u, w_ctrl, att)
        omega_d = actuate(u, vp, w, u_act)
        rk4_step(x, u_act, omega_d, vp, pr, t, dt, work)
        t += dt
        on_ground = False
        if ground:
            on_ground = ground_contact(x, u_act, plant_mass(pr, t), vp[VP_G])
            if on_ground:
                cs[CS_INIT] = 0.0   # landed: loops re-initialise (no integrator wind-up on the ground)
    for i in range(4):
        out[i] = u_act[i]
        out[4 + i] = math.sqrt(w[i]) if w[i] > 0.0 else 0.0
    out[8] = omega_d
    out[9] = 1.0 if on_ground else 0.0
    return t


@njit(cache=True)
def acceleration(x, u_act, omega_d, vp, pr, t, dx, mu):
    """State derivative at time t (for the reported acceleration)."""
    disturbance(pr, t, mu)
    derivative(x, u_act, omega_d, plant_mass(pr, t), mu, vp, dx)
