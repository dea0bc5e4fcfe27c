"""The closed-loop simulator: N vehicles, each its own plant, controller and noise, at 1 kHz.

One kernel serves the single-vehicle path (N = 1, full-rate log for metrics and figures) and
the robustness sweep (N = 1000, summaries only); vehicles run in parallel threads with no shared
state, so a vehicle's trajectory does not depend on the batch it flies in.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from asmc_offboard.core.dynamics import actuate, ground_contact, plant_mass, rk4_step
from asmc_offboard.core.layout import (
    CS_ATT_D,
    CS_CH,
    CS_S,
    CS_UACC,
    DIVERGE_ERR_M,
    FAIL_DIVERGED,
    FAIL_ROTOR,
    FAIL_TILT,
    L_ATTD,
    L_CH,
    L_GH,
    L_OMD,
    L_REF,
    L_S,
    L_T,
    L_U,
    L_UACC,
    L_X,
    NCS,
    NLOG,
    NSUM,
    R_POS,
    ROTOR_SAT_FAIL_S,
    S_FAIL_T,
    S_FAILED,
    S_MAX_ERR,
    S_MAX_ERR_SS,
    S_MAX_TILT,
    S_ROTOR_SAT_S,
    S_SS_N,
    S_SS_SQ,
    S_TV_U1,
    S_TV_U1_SS,
    SO_GROUND,
    SO_JITTER,
    SO_NATT,
    SO_NPOS,
    SO_NRATE,
    SO_NVEL,
    SO_SEED,
    SO_TCTRL,
    TILT_FAIL_RAD,
    VP_G,
    X_EUL,
    X_POS,
)
from asmc_offboard.core.loops import controller_step
from asmc_offboard.core.noise import gaussian, uniform01
from asmc_offboard.core.reference import reference_at


@njit(cache=True)
def measure(x, so, vehicle, step, xm):
    """The controller's view of the state: x plus seeded Gaussian sensor noise."""
    seed = int(so[SO_SEED])
    sig = (so[SO_NPOS], so[SO_NVEL], so[SO_NATT], so[SO_NRATE])
    for i in range(12):
        s = sig[i // 3]
        xm[i] = x[i] + (s * gaussian(seed, vehicle, step, i) if s > 0.0 else 0.0)


@njit(cache=True)
def next_control_time(t, so, vehicle, step):
    """When the controller runs next: period SO_TCTRL, each gap jittered by ±SO_JITTER of it."""
    tc = so[SO_TCTRL]
    j = so[SO_JITTER]
    if j > 0.0:
        tc *= 1.0 + j * (2.0 * uniform01(int(so[SO_SEED]), vehicle, step, 63) - 1.0)
    return t + tc


@njit(cache=True)
def write_log(log, row, t, x, ref, u_act, cs, omega_d):
    log[row, L_T] = t
    for i in range(12):
        log[row, L_X + i] = x[i]
        log[row, L_REF + i] = ref[i]
    for i in range(4):
        log[row, L_U + i] = u_act[i]
    for i in range(3):
        log[row, L_UACC + i] = cs[CS_UACC + i]
        log[row, L_ATTD + i] = cs[CS_ATT_D + i]
    for j in range(6):
        log[row, L_S + j] = cs[CS_S + j]
        log[row, L_GH + j] = cs[CS_CH + 3 * j + 1]
        log[row, L_CH + j] = cs[CS_CH + 3 * j + 2]
    log[row, L_OMD] = omega_d


@njit(cache=True)
def run_vehicle(i, kind, x, cs, cp, chp, vp, pr, so, rp, n_steps, dt, ss_step, log_every, log,
                summary):
    """Fly vehicle i for n_steps physics steps; x and cs are its own (modified in place)."""
    xm = np.zeros(12)
    ref = np.zeros(12)
    u = np.zeros(4)
    u_act = np.zeros(4)
    w = np.zeros(4)
    w_ctrl = np.zeros(4)
    att = np.zeros(9)
    work = np.zeros((6, 12))
    t_next = 0.0
    t_last = 0.0
    omega_d = 0.0
    prev_u1 = 0.0
    sat_run_s = 0.0
    n_log = log.shape[0]
    for k in range(n_steps):
        t = k * dt
        reference_at(rp, t, ref)
        if t >= t_next - 1e-12:
            measure(x, so, 0, k, xm)
            dt_ctrl = dt if k == 0 else t - t_last
            controller_step(kind, cs, cp, chp, xm, ref, dt_ctrl, u, w_ctrl, att)
            t_last = t
            t_next = next_control_time(t, so, 0, k)
        omega_d = actuate(u, vp, w, u_act)
        # --- summaries at full rate ---
        err = math.sqrt((x[X_POS] - ref[R_POS]) ** 2 + (x[X_POS + 1] - ref[R_POS + 1]) ** 2
                        + (x[X_POS + 2] - ref[R_POS + 2]) ** 2)
        tilt = math.acos(min(1.0, math.cos(x[X_EUL]) * math.cos(x[X_EUL + 1])))
        summary[S_MAX_ERR] = max(summary[S_MAX_ERR], err)
        summary[S_MAX_TILT] = max(summary[S_MAX_TILT], tilt)
        if k > 0:
            summary[S_TV_U1] += abs(u_act[0] - prev_u1)
        if k >= ss_step:
            summary[S_SS_SQ] += err * err
            summary[S_SS_N] += 1.0
            summary[S_MAX_ERR_SS] = max(summary[S_MAX_ERR_SS], err)
            if k > ss_step:
                summary[S_TV_U1_SS] += abs(u_act[0] - prev_u1)
        prev_u1 = u_act[0]
        saturated = abs(u_act[0] - u[0]) > 1e-9 or abs(u_act[1] - u[1]) > 1e-12 \
            or abs(u_act[2] - u[2]) > 1e-12
        sat_run_s = sat_run_s + dt if saturated else 0.0
        summary[S_ROTOR_SAT_S] += dt if saturated else 0.0
        if log_every > 0 and k % log_every == 0 and k // log_every < n_log:
            write_log(log, k // log_every, t, x, ref, u_act, cs, omega_d)
        failed = 0
        if not (err < DIVERGE_ERR_M):          # also catches NaN
            failed = FAIL_DIVERGED
        elif tilt > TILT_FAIL_RAD:
            failed = FAIL_TILT
        elif sat_run_s > ROTOR_SAT_FAIL_S:
            failed = FAIL_ROTOR
        if failed != 0:
            summary[S_FAILED] = failed
            summary[S_FAIL_T] = t
            return
        rk4_step(x, u_act, omega_d, vp, pr, t, dt, work)
        if so[SO_GROUND] > 0.5:
            ground_contact(x, u_act, plant_mass(pr, t + dt), vp[VP_G])


@njit(parallel=True, cache=True)
def simulate_batch(kind, x0, cs0, cp, chp, vp, pr, so, rp, n_steps, dt, ss_step, log_every,
                   logs, summary):
    """Fly N vehicles (leading axis of every array). logs: (N, n_log, NLOG); summary: (N, NSUM)."""
    n = x0.shape[0]
    for i in prange(n):
        x = x0[i].copy()
        cs = cs0[i].copy()
        run_vehicle(i, kind, x, cs, cp[i], chp[i], vp[i], pr[i], so[i], rp[i], n_steps, dt,
                    ss_step, log_every, logs[i], summary[i])


def empty_outputs(n: int, n_steps: int, log_every: int) -> tuple[np.ndarray, np.ndarray]:
    """Allocate the log and summary arrays for a batch run."""
    n_log = 0 if log_every <= 0 else (n_steps + log_every - 1) // log_every
    return np.zeros((n, max(n_log, 1) if n_log else 0, NLOG)), np.zeros((n, NSUM))


__all__ = ["simulate_batch", "run_vehicle", "empty_outputs", "NCS"]
