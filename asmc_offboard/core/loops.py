"""The control loops as compiled step functions on the controller state array `cs`.

- `asmc_outer`: the paper's position loop on three sliding channels (ASMC or benchmark law).
- `asmc_inner`: the paper's attitude loop (Eq. 18 corrected) on three more channels.
- `pid_outer` / `pid_attitude` / `rate_loop`: the PX4-style cascade baseline.
- `controller_step`: one full control update (outer → converter → filter → inner → u1..u4).

Everything is ENU/FLU, SI units; `xm` is the measured 12-state, `ref` the 12-slot reference.
"""

from __future__ import annotations

import math

from numba import njit

from asmc_offboard.core.command_filter import filter_reset, filter_step
from asmc_offboard.core.converter import clip_acceleration, convert
from asmc_offboard.core.dynamics import mix_to_rotor_sq, omega_d_of
from asmc_offboard.core.layout import (
    CH_DRAGG,
    CH_DRAGMAX,
    CH_K1,
    CH_K2,
    CP_AP,
    CP_B,
    CP_D,
    CP_G,
    CP_IX,
    CP_IY,
    CP_IZ,
    CP_JR,
    CP_L,
    CP_M0,
    CP_PXY,
    CP_PZ,
    CP_Q,
    CP_RD,
    CP_RI,
    CP_RIMAX,
    CP_RMAX,
    CP_RP,
    CP_TILT,
    CP_UXY,
    CP_UZMAX,
    CP_UZMIN,
    CP_VDXY,
    CP_VDZ,
    CP_VIMAX,
    CP_VIXY,
    CP_VIZ,
    CP_VMAXXY,
    CP_VMAXZ,
    CP_VPXY,
    CP_VPZ,
    CP_WF,
    CP_ZEROSURF,
    CP_ZETA,
    CS_ATT_D,
    CS_DRAG,
    CS_FILT,
    CS_INIT,
    CS_INNER_SAT,
    CS_OMEGA_D,
    CS_RATE_DF,
    CS_RATE_EPREV,
    CS_RATE_I,
    CS_S,
    CS_SAT,
    CS_U,
    CS_UACC,
    CS_VEL_DF,
    CS_VEL_EPREV,
    CS_VEL_I,
    KIND_BENCHMARK,
    KIND_PID,
    R_YAW,
    X_EUL,
    X_EUL_RATE,
)
from asmc_offboard.core.sliding import channel_step, init_channel

D_FILTER_TAU_S = 1.0 / (2.0 * math.pi * 20.0)   # 20 Hz low-pass on PID derivative terms


@njit(cache=True)
def wrap_pi(a):
    """Angle wrapped to [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def drag_step(cs, j, s, v_ref, g, freeze, dt):
    """Adaptive linear-drag term of outer channel j (docs/control-law.md): returns −θ̂ v_d.

    The lumped disturbance is modelled as Γ̂ + θ̂ v_d, θ̂ [1/s] the drag per unit mass along j
    (negative for a drag), adapted as dθ̂/dt = s v_d / γ_θ (the Lyapunov-matched gradient law) and
    projected to |θ̂| ≤ θmax; held while the command saturates. Off when γ_θ = 0."""
    gamma_d = g[CH_DRAGG]
    if gamma_d <= 0.0:
        return 0.0
    th = cs[CS_DRAG + j]
    if not freeze:
        lim = g[CH_DRAGMAX]
        cs[CS_DRAG + j] = min(max(th + dt * s * v_ref / gamma_d, -lim), lim)
    return -th * v_ref


@njit(cache=True)
def asmc_outer(cs, cp, chp, xm, ref, benchmark, dt):
    """Position loop: returns the clipped acceleration command (ux, uy, uz) and sets CS_SAT."""
    first = cs[CS_INIT] < 0.5
    zero_surface = cp[CP_ZEROSURF] > 0.5
    freeze = cs[CS_SAT] > 0.5
    u = [0.0, 0.0, 0.0]
    for j in range(3):
        g = chp[j]
        e = xm[j] - ref[j]
        e_dot = xm[3 + j] - ref[3 + j]
        if first:
            init_channel(cs, j, e, e_dot, g, zero_surface)
            cs[CS_DRAG + j] = 0.0
        s, sw = channel_step(cs, j, e, e_dot, g, cp[CP_Q], benchmark, freeze, dt)
        cs[CS_S + j] = s
        sw += drag_step(cs, j, s, ref[3 + j], g, freeze, dt)
        u[j] = ref[6 + j] - g[CH_K1] * e_dot - g[CH_K2] * e + sw
    ux, uy, uz, sat = clip_acceleration(u[0], u[1], u[2], cp[CP_UXY], cp[CP_UZMIN], cp[CP_UZMAX])
    cs[CS_SAT] = 1.0 if sat else 0.0
    return ux, uy, uz


@njit(cache=True)
def filtered_attitude(cs, cp, phi_d, theta_d, psi_d, first, dt, att):
    """Pass (φd, θd, ψd) through the command filter; fills att = (η_d, η̇_d, η̈_d) (9 values)."""
    cmds = (phi_d, theta_d, psi_d)
    for j in range(3):
        base = CS_FILT + 2 * j
        cmd = cmds[j]
        if j == 2:   # follow yaw the short way round: the filter state is unwrapped
            cmd = cs[base] + wrap_pi(cmd - cs[base]) if not first else cmd
        if first:
            filter_reset(cs, base, cmd)
        xf, vf, af = filter_step(cs, base, cmd, cp[CP_WF], cp[CP_ZETA], dt)
        att[j] = xf
        att[3 + j] = vf
        att[6 + j] = af


@njit(cache=True)
def asmc_inner(cs, cp, chp, xm, att, benchmark, first, dt):
    """Attitude loop (docs/control-law.md, inner): torques (u2, u3, u4) [N m] tracking att = (η_d, η̇_d, η̈_d)."""
    ix, iy, iz, jr = cp[CP_IX], cp[CP_IY], cp[CP_IZ], cp[CP_JR]
    a1 = (iy - iz) / ix
    a2 = jr / ix
    a3 = (iz - ix) / iy
    a4 = jr / iy
    a5 = (ix - iy) / iz
    dphi, dtheta, dpsi = xm[X_EUL_RATE], xm[X_EUL_RATE + 1], xm[X_EUL_RATE + 2]
    omega_d = cs[CS_OMEGA_D]
    zero_surface = cp[CP_ZEROSURF] > 0.5
    freeze = cs[CS_INNER_SAT] > 0.5
    cs[CS_INNER_SAT] = 0.0
    drift = (a1 * dtheta * dpsi + a2 * dtheta * omega_d,
             a3 * dphi * dpsi + a4 * dphi * omega_d,
             a5 * dphi * dtheta)
    inertia = (ix, iy, iz)
    tau = [0.0, 0.0, 0.0]
    for j in range(3):
        ch = 3 + j
        g = chp[ch]
        e = xm[6 + j] - att[j]
        if j == 2:
            e = wrap_pi(e)
        e_dot = xm[9 + j] - att[3 + j]
        if first:
            init_channel(cs, ch, e, e_dot, g, zero_surface)
        s, sw = channel_step(cs, ch, e, e_dot, g, cp[CP_Q], benchmark, freeze, dt)
        cs[CS_S + ch] = s
        tau[j] = inertia[j] * (att[6 + j] - drift[j] - g[CH_K1] * e_dot - g[CH_K2] * e + sw)
    return tau[0], tau[1], tau[2]


@njit(cache=True)
def lowpass_derivative(cs, prev_slot, df_slot, err, first, dt):
    """Derivative of err, low-passed at 20 Hz (PID D terms); zero on the first step."""
    if first:
        cs[prev_slot] = err
        cs[df_slot] = 0.0
        return 0.0
    raw = (err - cs[prev_slot]) / dt
    cs[prev_slot] = err
    a = dt / (dt + D_FILTER_TAU_S)
    cs[df_slot] += a * (raw - cs[df_slot])
    return cs[df_slot]


@njit(cache=True)
def pid_outer(cs, cp, xm, ref, dt):
    """PX4-style position P → velocity PID with feed-forward: acceleration command (ux, uy, uz)."""
    first = cs[CS_INIT] < 0.5
    if first:
        for j in range(3):
            cs[CS_VEL_I + j] = 0.0
    vsp = [0.0, 0.0, 0.0]
    for j in range(3):
        kp = cp[CP_PZ] if j == 2 else cp[CP_PXY]
        vsp[j] = ref[3 + j] + kp * (ref[j] - xm[j])
    vxy = math.sqrt(vsp[0] ** 2 + vsp[1] ** 2)
    if vxy > cp[CP_VMAXXY]:
        vsp[0] *= cp[CP_VMAXXY] / vxy
        vsp[1] *= cp[CP_VMAXXY] / vxy
    vsp[2] = min(max(vsp[2], -cp[CP_VMAXZ]), cp[CP_VMAXZ])
    acc = [0.0, 0.0, 0.0]
    lim = cp[CP_VIMAX]
    for j in range(3):
        z = j == 2
        kp, ki, kd = ((cp[CP_VPZ], cp[CP_VIZ], cp[CP_VDZ]) if z
                      else (cp[CP_VPXY], cp[CP_VIXY], cp[CP_VDXY]))
        ev = vsp[j] - xm[3 + j]
        d = lowpass_derivative(cs, CS_VEL_EPREV + j, CS_VEL_DF + j, ev, first, dt)
        acc[j] = ref[6 + j] + kp * ev + cs[CS_VEL_I + j] + kd * d
        if not (cs[CS_SAT] > 0.5):   # conditional integration: no wind-up while saturated
            cs[CS_VEL_I + j] = min(max(cs[CS_VEL_I + j] + ki * ev * dt, -lim), lim)
    ux, uy, uz, sat = clip_acceleration(acc[0], acc[1], acc[2], cp[CP_UXY], cp[CP_UZMIN],
                                        cp[CP_UZMAX])
    cs[CS_SAT] = 1.0 if sat else 0.0
    return ux, uy, uz


@njit(cache=True)
def rate_loop(cs, cp, xm, rate_sp, first, dt):
    """PID on Euler-angle rates: torques (u2, u3, u4) [N m] for the rate set-point (rad/s)."""
    if first:
        for j in range(3):
            cs[CS_RATE_I + j] = 0.0
    inertia = (cp[CP_IX], cp[CP_IY], cp[CP_IZ])
    lim = cp[CP_RIMAX]
    tau = [0.0, 0.0, 0.0]
    for j in range(3):
        er = rate_sp[j] - xm[9 + j]
        d = lowpass_derivative(cs, CS_RATE_EPREV + j, CS_RATE_DF + j, er, first, dt)
        alpha = cp[CP_RP + j] * er + cs[CS_RATE_I + j] + cp[CP_RD + j] * d
        cs[CS_RATE_I + j] = min(max(cs[CS_RATE_I + j] + cp[CP_RI + j] * er * dt, -lim), lim)
        tau[j] = inertia[j] * alpha
    return tau[0], tau[1], tau[2]


@njit(cache=True)
def pid_attitude(cs, cp, xm, phi_d, theta_d, psi_d, first, dt):
    """PX4-style attitude P → rate PID: torques (u2, u3, u4) [N m]."""
    errs = (phi_d - xm[X_EUL], theta_d - xm[X_EUL + 1], wrap_pi(psi_d - xm[X_EUL + 2]))
    rate_sp = [0.0, 0.0, 0.0]
    for j in range(3):
        r = cp[CP_AP + j] * errs[j]
        rmax = cp[CP_RMAX + j]
        rate_sp[j] = min(max(r, -rmax), rmax)
    return rate_loop(cs, cp, xm, rate_sp, first, dt)


@njit(cache=True)
def attitude_loop(cs, cp, chp, inner_pid, benchmark, xm, phi_d, theta_d, psi_d, first, dt, att):
    """Track (φd, θd, ψd): the inner ASMC behind the command filter, or the PID attitude loop."""
    cs[CS_ATT_D] = phi_d
    cs[CS_ATT_D + 1] = theta_d
    cs[CS_ATT_D + 2] = psi_d
    if inner_pid:
        return pid_attitude(cs, cp, xm, phi_d, theta_d, psi_d, first, dt)
    filtered_attitude(cs, cp, phi_d, theta_d, psi_d, first, dt, att)
    return asmc_inner(cs, cp, chp, xm, att, benchmark, first, dt)


@njit(cache=True)
def finish_command(cs, cp, u1, u2, u3, u4, w, u_out):
    """Store the command, estimate Ωd from the nominal mixer (for the inner loop's gyro term)."""
    u_out[0] = u1
    u_out[1] = u2
    u_out[2] = u3
    u_out[3] = u4
    for i in range(4):
        cs[CS_U + i] = u_out[i]
    mix_to_rotor_sq(u1, u2, u3, u4, cp[CP_L], cp[CP_B], cp[CP_D], w)
    cs[CS_OMEGA_D] = omega_d_of(w)
    cs[CS_INIT] = 1.0


@njit(cache=True)
def controller_step(kind, cs, cp, chp, xm, ref, dt, u_out, w, att):
    """One full control update: fills u_out = (u1 [N], u2, u3, u4 [N m]).

    kind: KIND_ASMC, KIND_BENCHMARK or KIND_PID. `w` (4) and `att` (9) are scratch arrays.
    """
    first = cs[CS_INIT] < 0.5
    benchmark = kind == KIND_BENCHMARK
    if kind == KIND_PID:
        ux, uy, uz = pid_outer(cs, cp, xm, ref, dt)
    else:
        ux, uy, uz = asmc_outer(cs, cp, chp, xm, ref, benchmark, dt)
    cs[CS_UACC] = ux
    cs[CS_UACC + 1] = uy
    cs[CS_UACC + 2] = uz
    u1, phi_d, theta_d, tilt_sat = convert(ux, uy, uz, xm[X_EUL + 2], cp[CP_M0], cp[CP_G],
                                           cp[CP_TILT])
    if tilt_sat:
        cs[CS_SAT] = 1.0
    u2, u3, u4 = attitude_loop(cs, cp, chp, kind == KIND_PID, benchmark, xm, phi_d, theta_d,
                               ref[R_YAW], first, dt, att)
    finish_command(cs, cp, u1, u2, u3, u4, w, u_out)
