# The paper's Section V scenarios (docs/model.md#scenarios). The figures were lost: the profiles are PROPOSED.
# mass: piecewise-linear plant mass; disturbance: per axis mu(t) = amp*sin(omega*t + phase) + offset
# + step*[t >= t_step], in m/s^2 (x, y, z) and rad/s^2 (roll, pitch, yaw).
physics_dt_s: 0.001
steady_state_from_s: 10.0
scenarios:
  A:
    description: "setpoint p_d = (1, 1, 2) m, nominal mass, no disturbance"
    duration_s: 20.0
    reference: {kind: setpoint, position_m: [1.0, 1.0, 2.0], yaw_rad: 0.0}
  B:
    description: "rising circle r = 1 m: x = sin(0.5t), y = 1 - cos(0.5t), z = 1 + 0.1t"
    duration_s: 40.0
    reference: {kind: rising_circle, center_m: [0.0, 1.0, 1.0], radius_m: 1.0, omega_rad_s: 0.5, climb_m_s: 0.1, yaw_rad: 0.0}
  C:
    description: "B's reference with an 0.18 kg payload discharged over 5-25 s and sinusoidal + step disturbances"
    duration_s: 40.0
    reference: {kind: rising_circle, center_m: [0.0, 1.0, 1.0], radius_m: 1.0, omega_rad_s: 0.5, climb_m_s: 0.1, yaw_rad: 0.0}
    mass: {start_kg: 0.83, ramp_start_s: 5.0, ramp_end_s: 25.0, end_kg: 0.65}
    disturbance:
      x: {amp: 0.5, omega: 0.5, phase: 0.0}
      y: {amp: 0.5, omega: 0.3, phase: 0.5}
      z: {amp: 0.5, omega: 0.4, phase: 0.0, step: 0.5, t_step: 20.0}
