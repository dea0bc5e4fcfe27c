# One motor at 80 % in a hover (ArduPilot SITL): SIM_ENGINE_MUL 0.8 first (its default, 0, would
# stop the motor), then SIM_ENGINE_FAIL 1 (a bitmask: bit 0 = servo 1, the + quad's right motor)
# at 18 s. Less total thrust and a roll torque (and a yaw torque from its rotor drag). Restored
# after the flight in reverse order (SIM_ENGINE_FAIL 0 first).
name: motor_loss_ardupilot
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 35
  max_speed_m_s: 3.0   # the takeoff after ArduPilot's 2.4 s spool-up jumps past 2 m/s
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}   # 0 - 5.6 s
  - {kind: hold, duration_s: 30.0}                     # 5.6 - 35.6 s: the loss at 18 s
  - {kind: land, speed_m_s: 0.4}
actions:
  - at_s: 17
    set_param: {name: SIM_ENGINE_MUL, value: 0.8}
  - at_s: 18
    set_param: {name: SIM_ENGINE_FAIL, value: 1}
on_refused: hold
restore_params: true
