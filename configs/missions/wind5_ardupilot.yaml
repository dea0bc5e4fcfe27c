# A 5 m/s wind from the south in a hover (ArduPilot SITL). SIM_WIND_T 1 first: by default SITL
# scales the wind by sqrt(height / 60 m) below 60 m (0.16 x at 1.5 m); with 1 the full speed
# blows at flight height. SIM_WIND_SPD 5 at 15 s, reached with SITL's SIM_WIND_TC (5 s) time
# constant; SIM_WIND_DIR stays 180 (from the south: it pushes north, +y ENU). Restored after.
name: wind5_ardupilot
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 35
  max_speed_m_s: 3.0   # the takeoff after ArduPilot's 2.4 s spool-up jumps past 2 m/s
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}   # 0 - 5.6 s
  - {kind: hold, duration_s: 32.0}                     # 5.6 - 37.6 s: the wind from 15 s
  - {kind: land, speed_m_s: 0.4}
actions:
  - at_s: 2
    set_param: {name: SIM_WIND_T, value: 1}
  - at_s: 15
    set_param: {name: SIM_WIND_SPD, value: 5.0}
on_refused: hold
restore_params: true
