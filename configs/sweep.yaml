# Randomisation ranges of the robustness sweep (`asmc-offboard sweep`). Each flight draws every
# quantity uniformly from [lo, hi] with a generator seeded by --seed. The base is scenario C's
# reference and payload schedule (discharged 5-25 s); the controller keeps the nominal model.
sweep:
  payload_fraction: [0.0, 0.4]        # extra mass at t = 0, as a fraction of the nominal 0.65 kg
  inertia_scale: [0.8, 1.2]           # each of Ixx, Iyy, Izz scaled independently
  disturbance:
    amp_m_s2: [0.0, 1.0]              # x, y, z sinusoid amplitudes
    omega_rad_s: [0.1, 1.0]           # their angular frequencies (phases uniform in [0, 2π))
    step_z_m_s2: [0.0, 1.0]           # the vertical step at t = 20 s
    amp_rot_rad_s2: [0.0, 1.0]        # roll, pitch, yaw sinusoid amplitudes
  initial:
    position_offset_m: [-0.5, 0.5]    # x, y, z offset from the origin start (no ground in the sweep)
    attitude_offset_rad: [-0.1, 0.1]  # roll, pitch, yaw
  noise:                              # sensor noise standard deviations
    position_m: [0.0, 0.01]
    velocity_m_s: [0.0, 0.02]
    attitude_rad: [0.0, 0.005]
    rate_rad_s: [0.0, 0.01]
  control:
    period_s: [0.001, 0.004]          # controller period (physics stays at 1 kHz)
    jitter: [0.0, 0.25]               # each gap uniformly ± this fraction of the period
