# A 10 m/s wind from the south with 2 m/s turbulence in a hover (ArduPilot SITL): SIM_WIND_T 1
# (full speed at flight height, see wind5_ardupilot), then SIM_WIND_TURB 2 and SIM_WIND_SPD 10 at
# 15 s (slewed in with SIM_WIND_TC, 5 s). The frame's drag at 10 m/s asks for about 30 deg of
# tilt into the wind, hence the 40 deg tilt limit. Restored after the flight.
name: wind10_ardupilot
safety:
  geofence_enu_m: {x: [-2.5, 2.5], y: [-2.5, 2.5], z: [-0.5, 3]}
  max_tilt_deg: 40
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
    set_param: {name: SIM_WIND_TURB, value: 2.0}
  - at_s: 15
    set_param: {name: SIM_WIND_SPD, value: 10.0}
on_refused: hold
restore_params: true
