# Offboard flight settings: timing of the session, thrust mapping and the `rates` level conversion.
# Units are in the key names. Values marked PROPOSED are engineering choices, not from the paper.
offboard:
  telemetry_rate_hz: 50.0         # LOCAL_POSITION_NED + ATTITUDE_QUATERNION rate asked for; the control loop runs once per sample (50 Hz: what a 2-core companion sustains against a mock at --speedup 3-4)
  stream_before_s: 1.2            # vehicle time of idle setpoints before asking for OFFBOARD/GUIDED (PX4 needs >= 1 s)
  stale_after_s: 0.5              # wall time without a fresh sample that ends the flight as a link loss (< 1 s)
  command_timeout_s: 3.0          # wall time to wait for a COMMAND_ACK / mode change
  ready_timeout_s: 60.0           # wall time to wait for the first position + attitude (ArduPilot SITL: ~40 s after boot)
  arm_timeout_s: 20.0             # wall time to keep retrying a TEMPORARILY_REJECTED arm
  land_timeout_s: 30.0            # wall time to wait for disarm after handing back into LAND
  lost_link_mode_timeout_s: 0.5   # wall time the hand-back's mode request waits after a link loss (no confirmation: the link is gone, the autopilot's own failsafe takes over)
  arm_retry_period_s: 0.2         # wall time between arm requests while the arm is TEMPORARILY_REJECTED
  stale_resend_period_s: 0.02     # wall time between re-sends of the last setpoint while no new sample arrives (keeps the autopilot's setpoint stream alive up to stale_after_s)
  connect_timeout_s: 15.0         # wall time fly / inspect wait for the vehicle's HEARTBEAT on --connect (--connect-timeout overrides)
  mock_connect_timeout_s: 90.0    # the same for the bundled mock vehicle fly starts itself (it boots first)
  mavsdk_stall_timeout_s: 0.3     # MAVSDK backend: no setpoint from the control loop this long and the link stops MAVSDK's own 20 Hz re-sending (Offboard.stop: Hold)
  idle_thrust_norm: 0.0           # thrust streamed before arming
  streams_off: [ATTITUDE, ATTITUDE_TARGET, GLOBAL_POSITION_INT]  # not needed on this link: stopped to save CPU
  estimator_reset_rate_hz: 10.0   # ODOMETRY asked for at this rate for its reset_counter (PX4 EKF2: yaw alignment after take-off, GPS position resets), so the plausibility gate takes a reported reset as a new reference instead of holding the flight (real PX4 SIH reset its yaw by 7.7 deg 13 s into a flight); ~2.4 kB/s; 0: not asked for. ArduPilot sends no ODOMETRY (refused: harmless)
  max_dt_s: 0.1                   # controller dt is clipped to this after a telemetry gap
  thrust:
    min_norm: 0.05                # PROPOSED saturation of the normalised thrust on the wire
    max_norm: 0.95
    tilt_compensation: true       # force = m0 (uz + g) / (cos(roll) cos(pitch)) of the measured attitude
    tilt_comp_max_rad: 0.8        # the compensation's divisor is floored at cos(this)
  rates:                          # torque -> body-rate setpoint (asmc_offboard/flight/rates.py)
    time_constant_s: [0.05, 0.05, 0.3]  # rate loop modelled as first order (docs/control-law.md). Chosen with inner_gains so that tau (k1 + C2 + c_hat_max) <= 0.9: the measured rate re-enters the setpoint with gain 1 - tau (k1 + C2 + C_hat/Phi), which must stay in (-1, 1) at 50 Hz. Yaw: the real yaw rate loops are slow (PX4 SIH: 130 ms delay + 140 ms lag, identified from a rates-level flight)
    rate_max_rad_s: [3.8, 3.8, 1.0]      # clip of the setpoint (PX4 MC_ROLLRATE_MAX 220 deg/s; yaw 1 rad/s: a yaw rate the vehicle cannot follow winds the yaw channel up)
    command_filter_omega_rad_s: 30.0  # the inner loop's command filter at the rates level (40 in the simulator): its second derivative enters the rate setpoint as tau * phi_dd_d. At 50 Hz 10 rad/s was needed (40 rad/s turned the outer loop's noisy roll command into saturating rate commands and a roll divergence on real PX4); at the rates level's 100 Hz, 30 rad/s flew real PX4 and ArduPilot with the controller's own x/y gains (docs/results/real-autopilots.md). Its lag at 10 rad/s was what made those gains whirl into a tilt breach at 50 Hz
    telemetry_rate_hz: 100.0      # the rates level's telemetry and control rate (the attitude level: telemetry_rate_hz above). The companion closes the attitude loop itself here, so its sample delay is in the inner loop: at 100 Hz (PX4 SIH delivers 94 Hz, 8 / 16 ms spacing; ArduPilot 100.2 Hz) with the 30 rad/s command filter the rising circle flew 0.093 m on real PX4 and 0.004 m on real ArduPilot with the controller's x/y gains, where at 50 Hz those gains whirled into a tilt breach 3-5 s into the takeoff (2 of 2 on real PX4, 2026-12-15). PROJECT CHOICE
    # outer_gains: {x: {k1: .., k2: .., c2: .., gamma: ..}, y: ...}  optional overrides of the controller's x / y / z channels at the rates level (none: the controller's own)
    inner_gains:                  # the rates level's inner loop, flown through the autopilot's rate loop at the telemetry rate (the controller's roll/pitch/yaw gains are for torque control at 1 kHz and diverged on real PX4 in 0.84 s). PROJECT CHOICE, measured on real PX4 and ArduPilot SITL (docs/results/real-autopilots.md)
      roll:  {k1: 6.0, k2: 9.0, c2: 8.0, gamma: 1.0, gamma_max: 10.0, c_hat_max: 4.0, adapt_filter_s: 0.3, adapt_noise_k: 2.0, adapt_leak_1_s: 0.05}
      pitch: {k1: 6.0, k2: 9.0, c2: 8.0, gamma: 1.0, gamma_max: 10.0, c_hat_max: 4.0, adapt_filter_s: 0.3, adapt_noise_k: 2.0, adapt_leak_1_s: 0.05}
      yaw:   {k1: 1.2, k2: 0.36, c2: 1.0, gamma: 2.0, c_hat_max: 0.5, gamma_max: 5.0, adapt_filter_s: 0.3, adapt_noise_k: 2.0, adapt_leak_1_s: 0.05}
  attitude_lead:                  # attitude level: lead for the autopilot's attitude loop (asmc_offboard/flight/attitude_lead.py)
    enabled: false                # off: on real PX4 SIH it shortened the lag by ~40 ms but did not change the RMSE beyond run-to-run spread (docs/results/real-autopilots.md)
    time_constant_s: auto         # auto: PX4 1/MC_ROLL_P, 1/MC_PITCH_P; ArduPilot ATC_INPUT_TC; or [roll, pitch] in s
    filter_omega_rad_s: 20.0      # derivative filter; noise above 1/tau is amplified at most tau * this
