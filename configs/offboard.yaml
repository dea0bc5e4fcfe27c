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
  idle_thrust_norm: 0.0           # thrust streamed before arming
  streams_off: [ATTITUDE, ODOMETRY, ATTITUDE_TARGET, GLOBAL_POSITION_INT]  # not needed on this link: stopped to save CPU
  max_dt_s: 0.1                   # controller dt is clipped to this after a telemetry gap
  thrust:
    min_norm: 0.05                # PROPOSED saturation of the normalised thrust on the wire
    max_norm: 0.95
    tilt_compensation: true       # force = m0 (uz + g) / (cos(roll) cos(pitch)) of the measured attitude
    tilt_comp_max_rad: 0.8        # the compensation's divisor is floored at cos(this)
  rates:                          # torque -> body-rate setpoint (asmc_offboard/rates.py)
    time_constant_s: [0.03, 0.03, 0.06]  # PROPOSED: rate loop modelled as first order. 1 / rate-loop P gain would be 0.05, 0.05, 0.1 s on the mock (P = 20, 20, 10 1/s); 0.6x that leaves margin for the 50 Hz sampling + link delay (the conversion feeds the measured rate back with gain 1 - tau (k1 + C2 + C_hat/Phi)); the ASMC absorbs the gain mismatch
    rate_max_rad_s: [3.8, 3.8, 3.5]      # clip of the setpoint (PX4 MC_*RATE_MAX 220/220/200 deg/s)
