"""Index layout of the flat float64 arrays the compiled kernels work on.

Numba kernels cannot take dataclasses, so parameters and states are packed into arrays whose
slots are named here once; `asmc_offboard.config.packing` converts the validated config dataclasses.
"""

# Plant state x (ENU world, FLU body, Z-Y-X Euler): position, velocity, Euler angles, Euler rates.
X_POS, X_VEL, X_EUL, X_EUL_RATE = 0, 3, 6, 9
NX = 12

# Vehicle (plant) parameters.
VP_M, VP_G, VP_L, VP_IX, VP_IY, VP_IZ, VP_JR, VP_B, VP_D, VP_WMAX, VP_LIMITS, VP_KDV = range(12)
NVP = 12
# VP_KDV: linear translational drag, acceleration -VP_KDV * v [1/s] (PX4 SIH's SIH_KDV / SIH_MASS);
# 0 (the paper's Eq. 8 and the default) leaves the model as published

# One sliding channel's gains (rows of a (6, NCHP) array: x, y, z, roll, pitch, yaw).
# CH_SFTAU, CH_NOISEK, CH_LEAK: the noise-robust Ĉ adaptation (docs/control-law.md); all 0 = the
# paper's Eq. 26-28 law.
(CH_K1, CH_K2, CH_C2, CH_GAMMA, CH_C0, CH_ALPHA, CH_EPS, CH_PHIUP, CH_PHIDN, CH_CMAX, CH_GMAX,
 CH_BND, CH_C1, CH_SFTAU, CH_NOISEK, CH_LEAK, CH_DRAGG, CH_DRAGMAX) = range(18)
NCHP = 18
# CH_DRAGG, CH_DRAGMAX: outer channels' adaptive linear-drag estimate (time constant, bound); 0 = off
CH_X, CH_Y, CH_Z, CH_ROLL, CH_PITCH, CH_YAW = range(6)

# Controller parameters (nominal model, converter limits, filter, PID cascade gains).
(CP_M0, CP_G, CP_IX, CP_IY, CP_IZ, CP_JR, CP_L, CP_B, CP_D,
 CP_UXY, CP_UZMIN, CP_UZMAX, CP_TILT, CP_WF, CP_ZETA, CP_Q, CP_ZEROSURF,
 CP_PXY, CP_PZ, CP_VPXY, CP_VIXY, CP_VDXY, CP_VPZ, CP_VIZ, CP_VDZ, CP_VIMAX, CP_VMAXXY, CP_VMAXZ,
 CP_AP, _ap1, _ap2, CP_RP, _rp1, _rp2, CP_RI, _ri1, _ri2, CP_RD, _rd1, _rd2, CP_RIMAX,
 CP_RMAX, _rm1, _rm2) = range(44)
NCP = 44

# Controller state: per channel (integral of e, Γ̂, Ĉ) then filter, PID memories and outputs.
CS_CH = 0                 # 6 channels x 3 slots: 3*j + (0: ∫e, 1: Γ̂, 2: Ĉ)
CS_FILT = 18              # command filter: (φf, φ̇f, θf, θ̇f, ψf, ψ̇f)
CS_INIT = 24              # 0 until the first update has initialised integrals and filters
CS_OMEGA_D = 25           # Ωd = −Ω1 + Ω2 − Ω3 + Ω4 of the last command [rad/s]
CS_VEL_I = 26             # PID velocity integrators (3) [m/s^2]
CS_RATE_I = 29            # PID rate integrators (3) [rad/s^2]
CS_VEL_EPREV = 32         # PID previous velocity error (3), for the D term
CS_RATE_EPREV = 35        # PID previous rate error (3)
CS_S = 38                 # sliding variables s of the 6 channels (output, for logs)
CS_UACC = 44              # outer-loop acceleration command (ux, uy, uz) [m/s^2]
CS_ATT_D = 47             # desired (φd, θd, ψd) before the filter [rad]
CS_U = 50                 # last command (u1 [N], u2, u3, u4 [N m])
CS_SAT = 54               # 1 while the outer command is saturated (anti-windup active)
CS_VEL_DF = 55            # PID low-passed velocity-error derivative (3)
CS_RATE_DF = 58           # PID low-passed rate-error derivative (3)
CS_ADAPT = 61             # 6 channels x 2 slots: 2*j + (0: low-passed s, 1: mean square of s - s_f)
CS_DRAG = 73              # outer channels' drag estimate θ̂ (x, y, z) [1/s]: d̂ = Γ̂ + θ̂ v_d
CS_INNER_SAT = 76         # 1 while the inner command is saturated downstream (rates level: the
                          # rate setpoint clipped): the inner channels hold ∫e and Γ̂
NCS = 77

# Reference r(t): position, velocity, acceleration (ENU), yaw, yaw rate, yaw acceleration.
R_POS, R_VEL, R_ACC, R_YAW, R_YAW_RATE, R_YAW_ACC = 0, 3, 6, 9, 10, 11
NR = 12

# Reference generator parameters: kind then up to 11 numbers.
REF_SETPOINT, REF_HELIX, REF_FIGURE8, REF_LINE = 0, 1, 2, 3
NRP = 12

# Plant profile: mass schedule, then six disturbance axes of (amp, omega, phase, offset, step, t_step).
PR_M0, PR_T0, PR_T1, PR_M1 = 0, 1, 2, 3
PR_DIST = 4
NPR = 4 + 6 * 6

# Simulation options per vehicle: sensor noise std devs, control period and jitter, seed.
SO_NPOS, SO_NVEL, SO_NATT, SO_NRATE, SO_TCTRL, SO_JITTER, SO_SEED, SO_GROUND = range(8)
NSO = 8

# Controller kinds.
KIND_ASMC, KIND_BENCHMARK, KIND_PID = 0, 1, 2

# Log columns of the simulator (one row per logged physics step).
L_T = 0
L_X = 1            # 12: plant state
L_REF = 13         # 12: reference
L_U = 25           # 4: applied u1..u4
L_UACC = 29        # 3: outer acceleration command
L_S = 32           # 6: sliding variables
L_GH = 38          # 6: Γ̂
L_CH = 44          # 6: Ĉ
L_ATTD = 50        # 3: desired attitude before the filter
L_OMD = 53         # Ωd of the plant
NLOG = 54

# Per-vehicle summary of a batch run (accumulated at full rate in the kernel).
(S_SS_SQ, S_SS_N, S_MAX_ERR, S_MAX_ERR_SS, S_TV_U1, S_TV_U1_SS, S_FAILED, S_FAIL_T, S_MAX_TILT,
 S_ROTOR_SAT_S) = range(10)
NSUM = 10

# Failure codes (S_FAILED).
FAIL_NONE, FAIL_DIVERGED, FAIL_TILT, FAIL_ROTOR = 0, 1, 2, 3
DIVERGE_ERR_M = 20.0
TILT_FAIL_RAD = 1.4
ROTOR_SAT_FAIL_S = 1.0
