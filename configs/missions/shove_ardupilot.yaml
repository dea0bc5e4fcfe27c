# A push in a hover (ArduPilot SITL): 5 m/s^2 along the body's right axis (SIM_SHOVE_Y, FRD) for
# 200 ms, started at 18 s by SIM_SHOVE_TIME (SITL sets it back to 0 when the shove ends): a
# 1 m/s kick sideways. Restored after the flight.
name: shove_ardupilot
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 35
  max_speed_m_s: 3.0   # the takeoff after ArduPilot's 2.4 s spool-up jumps past 2 m/s
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}   # 0 - 5.6 s
  - {kind: hold, duration_s: 30.0}                     # 5.6 - 35.6 s: the shove at 18 s
  - {kind: land, speed_m_s: 0.4}
actions:
  - at_s: 18
    set_param: {name: SIM_SHOVE_Y, value: 5.0}
  - at_s: 18
    set_param: {name: SIM_SHOVE_TIME, value: 200}
on_refused: hold
restore_params: true
