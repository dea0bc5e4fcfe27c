# The paper's own adaptation law (Eq. 26-28 unmodified: no s filter, no noise dead zone, no leakage),
# with every other value as in controller.yaml: `--config configs/controller_paper.yaml` flies it.
# On real PX4 SIH it ratchets the outer Ĉ to its cap and ends in a tilt breach (docs/results/real-autopilots.md).
# Controller parameters. The paper's Tables 3-4 were lost: every gain below is the PROPOSED set of
# docs/control-law.md ("stable on all three scenarios in an independent check") unless marked otherwise.
# Channels x, y, z form the outer (position) loop, roll, pitch, yaw the inner (attitude) loop.
# Units: k1 [1/s], k2 [1/s^2], c2 [1/s], gamma [s * (unit of s)^-1 ... see docs/control-law.md], c_hat [m/s^2 or rad/s^2],
# gamma_max [m/s^2 outer, rad/s^2 inner], boundary Φ [unit of s].
asmc:
  q_sign: 1                  # +1: Baek et al. reading of Eq. 26-28 (default); -1: the seed's printed sign
  surface_init: zero_surface # zero_surface: ∫e(0) chosen so s(0)=0 (integral SMC, no reaching phase); zero_integral: ∫e(0)=0
  channels:
    x:     {k1: 2.0,  k2: 1.0,  c2: 2.0,  gamma: 0.5,  c_hat0: 0.1, alpha: 1.0, eps: 0.05, phi_up: 2.0,  phi_down: 1.0, c_hat_max: 5.0,  gamma_max: 3.0,  boundary: 1.0, c1: 1.0}
    y:     {k1: 2.0,  k2: 1.0,  c2: 2.0,  gamma: 0.5,  c_hat0: 0.1, alpha: 1.0, eps: 0.05, phi_up: 2.0,  phi_down: 1.0, c_hat_max: 5.0,  gamma_max: 3.0,  boundary: 1.0, c1: 1.0}
    z:     {k1: 4.0,  k2: 4.0,  c2: 3.0,  gamma: 0.2,  c_hat0: 0.1, alpha: 1.0, eps: 0.05, phi_up: 2.0,  phi_down: 1.0, c_hat_max: 5.0,  gamma_max: 4.0,  boundary: 1.0, c1: 1.0}
    roll:  {k1: 16.0, k2: 64.0, c2: 15.0, gamma: 0.05, c_hat0: 0.1, alpha: 1.0, eps: 0.05, phi_up: 10.0, phi_down: 5.0, c_hat_max: 20.0, gamma_max: 50.0, boundary: 1.0, c1: 2.0}
    pitch: {k1: 16.0, k2: 64.0, c2: 15.0, gamma: 0.05, c_hat0: 0.1, alpha: 1.0, eps: 0.05, phi_up: 10.0, phi_down: 5.0, c_hat_max: 20.0, gamma_max: 50.0, boundary: 1.0, c1: 2.0}
    yaw:   {k1: 16.0, k2: 64.0, c2: 15.0, gamma: 0.05, c_hat0: 0.1, alpha: 1.0, eps: 0.05, phi_up: 10.0, phi_down: 5.0, c_hat_max: 20.0, gamma_max: 50.0, boundary: 1.0, c1: 0.5}
  converter:                 # PROPOSED limits (docs/control-law.md)
    acc_xy_max_m_s2: 6.0     # |ux|, |uy|
    acc_z_min_m_s2: -6.0     # uz lower bound (keeps uz + g > 0)
    acc_z_max_m_s2: 8.0
    tilt_max_rad: 0.6        # |φd|, |θd|
  command_filter:            # PROPOSED second-order filter for φd, θd and their derivatives
    omega_rad_s: 40.0
    zeta: 1.0

# PX4-style cascade (position P -> velocity PID -> attitude P -> rate PID), the baseline a PX4 user
# flies. Gains follow PX4's defaults in spirit (MPC_XY_P 0.95, MPC_Z_P 1.0, MPC_XY_VEL_P_ACC 1.8, ...)
# converted to this model's SI units (rate loop output is angular acceleration, rad/s^2). PROPOSED.
pid:
  pos_p_xy: 0.95           # 1/s
  pos_p_z: 1.0             # 1/s
  vel_p_xy: 1.8            # 1/s
  vel_i_xy: 0.4            # 1/s^2
  vel_d_xy: 0.2            # -
  vel_p_z: 4.0
  vel_i_z: 2.0
  vel_d_z: 0.0
  vel_i_max_m_s2: 3.0      # integrator clamp (acceleration units)
  vel_max_xy_m_s: 12.0
  vel_max_z_m_s: 3.0
  att_p: [6.5, 6.5, 2.8]   # roll, pitch, yaw: 1/s (MC_ROLL_P, MC_PITCH_P, MC_YAW_P)
  rate_p: [20.0, 20.0, 10.0]   # 1/s  (angular acceleration per rate error)
  rate_i: [10.0, 10.0, 5.0]    # 1/s^2
  rate_d: [0.3, 0.3, 0.0]      # -
  rate_i_max_rad_s2: 20.0
  rate_max_rad_s: [3.8, 3.8, 3.5]  # MC_ROLLRATE_MAX etc. (220, 220, 200 deg/s)
