"""Validated config dataclasses → the flat arrays the compiled kernels take (layout.py)."""

from __future__ import annotations

import numpy as np

from asmc_offboard.config import CHANNELS, ControllerConfig, VehicleParams
from asmc_offboard.core import layout as L


def pack_vehicle(v: VehicleParams) -> np.ndarray:
    vp = np.zeros(L.NVP)
    vp[L.VP_M], vp[L.VP_G], vp[L.VP_L] = v.mass_kg, v.g_m_s2, v.arm_m
    vp[L.VP_IX], vp[L.VP_IY], vp[L.VP_IZ], vp[L.VP_JR] = (
        v.ixx_kg_m2, v.iyy_kg_m2, v.izz_kg_m2, v.jr_kg_m2)
    vp[L.VP_B], vp[L.VP_D] = v.thrust_coeff, v.drag_coeff
    vp[L.VP_WMAX] = v.omega_max_rad_s
    vp[L.VP_LIMITS] = 1.0 if v.rotor_limits else 0.0
    return vp


def pack_channels(cfg: ControllerConfig) -> np.ndarray:
    chp = np.zeros((6, L.NCHP))
    for j, name in enumerate(CHANNELS):
        g = cfg.asmc.channel(name)
        chp[j] = (g.k1, g.k2, g.c2, g.gamma, g.c_hat0, g.alpha, g.eps, g.phi_up, g.phi_down,
                  g.c_hat_max, g.gamma_max, g.boundary, g.c1, g.adapt_filter_s, g.adapt_noise_k,
                  g.adapt_leak_1_s, g.drag_gamma, g.drag_max_1_s)
    return chp


def pack_controller(cfg: ControllerConfig, nominal: VehicleParams) -> np.ndarray:
    """Controller parameters; the model terms are the NOMINAL vehicle's (what the controller knows)."""
    cp = np.zeros(L.NCP)
    a, p, lim = cfg.asmc, cfg.pid, cfg.asmc.limits
    cp[L.CP_M0], cp[L.CP_G] = nominal.mass_kg, nominal.g_m_s2
    cp[L.CP_IX], cp[L.CP_IY], cp[L.CP_IZ], cp[L.CP_JR] = (
        nominal.ixx_kg_m2, nominal.iyy_kg_m2, nominal.izz_kg_m2, nominal.jr_kg_m2)
    cp[L.CP_L], cp[L.CP_B], cp[L.CP_D] = nominal.arm_m, nominal.thrust_coeff, nominal.drag_coeff
    cp[L.CP_UXY], cp[L.CP_UZMIN], cp[L.CP_UZMAX] = (
        lim.acc_xy_max_m_s2, lim.acc_z_min_m_s2, lim.acc_z_max_m_s2)
    cp[L.CP_TILT] = lim.tilt_max_rad
    cp[L.CP_WF], cp[L.CP_ZETA] = a.filter_omega_rad_s, a.filter_zeta
    cp[L.CP_Q] = float(a.q_sign)
    cp[L.CP_ZEROSURF] = 1.0 if a.surface_init == "zero_surface" else 0.0
    cp[L.CP_PXY], cp[L.CP_PZ] = p.pos_p_xy, p.pos_p_z
    cp[L.CP_VPXY], cp[L.CP_VIXY], cp[L.CP_VDXY] = p.vel_p_xy, p.vel_i_xy, p.vel_d_xy
    cp[L.CP_VPZ], cp[L.CP_VIZ], cp[L.CP_VDZ] = p.vel_p_z, p.vel_i_z, p.vel_d_z
    cp[L.CP_VIMAX], cp[L.CP_VMAXXY], cp[L.CP_VMAXZ] = (
        p.vel_i_max_m_s2, p.vel_max_xy_m_s, p.vel_max_z_m_s)
    cp[L.CP_AP:L.CP_AP + 3] = p.att_p
    cp[L.CP_RP:L.CP_RP + 3] = p.rate_p
    cp[L.CP_RI:L.CP_RI + 3] = p.rate_i
    cp[L.CP_RD:L.CP_RD + 3] = p.rate_d
    cp[L.CP_RIMAX] = p.rate_i_max_rad_s2
    cp[L.CP_RMAX:L.CP_RMAX + 3] = p.rate_max_rad_s
    return cp


