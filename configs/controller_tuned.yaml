# Tuned by `asmc-offboard tune` on 2026-12-14 from configs/controller.yaml: scenario C, n = 200, seed 0, 80 evaluations.
# Objective: p95 RMSE + 0.001 x median thrust TV rate + 10 x failure rate. PROPOSED gains.
# Held-out seed 1 (200 flights): p95 RMSE 0.0702 -> 0.0124 m, median thrust TV rate 32.9 -> 30.6 N/s.
# Trade-off: z error dynamics k1 = 1.1, k2 = 8.8 are lightly damped (zeta = 0.18): scenario A then
# overshoots 49 % in z (default gains: 0 %). The objective sees only scenario C's tracking.
asmc:
  q_sign: 1
  surface_init: zero_surface
  channels:
    x:
      k1: 2.790773861405244
      k2: 5.865716447550195
      c2: 2.153936230596488
      gamma: 0.07656305517109863
      c_hat0: 0.1
      alpha: 1.0
      eps: 0.05
      phi_up: 2.0
      phi_down: 1.0
      c_hat_max: 5.0
      gamma_max: 3.0
      boundary: 1.0
      c1: 1.0
    y:
      k1: 2.790773861405244
      k2: 5.865716447550195
      c2: 2.153936230596488
      gamma: 0.07656305517109863
      c_hat0: 0.1
      alpha: 1.0
      eps: 0.05
      phi_up: 2.0
      phi_down: 1.0
      c_hat_max: 5.0
      gamma_max: 3.0
      boundary: 1.0
      c1: 1.0
    z:
      k1: 1.0953223298512533
      k2: 8.847683454475188
      c2: 4.034412148440528
      gamma: 1.5214348920154361
      c_hat0: 0.1
      alpha: 1.0
      eps: 0.05
      phi_up: 2.0
      phi_down: 1.0
      c_hat_max: 5.0
      gamma_max: 4.0
      boundary: 1.0
      c1: 1.0
    roll:
      k1: 16.0
      k2: 64.0
      c2: 15.0
      gamma: 0.05
      c_hat0: 0.1
      alpha: 1.0
      eps: 0.05
      phi_up: 10.0
      phi_down: 5.0
      c_hat_max: 20.0
      gamma_max: 50.0
      boundary: 1.0
      c1: 2.0
    pitch:
      k1: 16.0
      k2: 64.0
      c2: 15.0
      gamma: 0.05
      c_hat0: 0.1
      alpha: 1.0
      eps: 0.05
      phi_up: 10.0
      phi_down: 5.0
      c_hat_max: 20.0
      gamma_max: 50.0
      boundary: 1.0
      c1: 2.0
    yaw:
      k1: 16.0
      k2: 64.0
      c2: 15.0
      gamma: 0.05
      c_hat0: 0.1
      alpha: 1.0
      eps: 0.05
      phi_up: 10.0
      phi_down: 5.0
      c_hat_max: 20.0
      gamma_max: 50.0
      boundary: 1.0
      c1: 0.5
  converter:
    acc_xy_max_m_s2: 6.0
    acc_z_min_m_s2: -6.0
    acc_z_max_m_s2: 8.0
    tilt_max_rad: 0.6
  command_filter:
    omega_rad_s: 40.0
    zeta: 1.0
pid:
  pos_p_xy: 0.95
  pos_p_z: 1.0
  vel_p_xy: 1.8
  vel_i_xy: 0.4
  vel_d_xy: 0.2
  vel_p_z: 4.0
  vel_i_z: 2.0
  vel_d_z: 0.0
  vel_i_max_m_s2: 3.0
  vel_max_xy_m_s: 12.0
  vel_max_z_m_s: 3.0
  att_p:
  - 6.5
  - 6.5
  - 2.8
  rate_p:
  - 20.0
  - 20.0
  - 10.0
  rate_i:
  - 10.0
  - 10.0
  - 5.0
  rate_d:
  - 0.3
  - 0.3
  - 0.0
  rate_i_max_rad_s2: 20.0
  rate_max_rad_s:
  - 3.8
  - 3.8
  - 3.5
