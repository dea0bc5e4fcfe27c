# The paper's scenario B reference (rising circle, r = 1 m, w = 0.5 rad/s, climb 0.1 m/s) as a
# flyable mission: take off to 1 m, settle, fly the circle, return above the origin and land.
# Positions are ENU metres relative to where the vehicle armed.
name: rising-circle
description: "Scenario B: x = sin(0.5t), y = 1 - cos(0.5t), z = 1 + 0.1t, entered through a 2 s speed ramp"
safety:
  geofence_enu_m: {x: [-3, 3], y: [-3, 4], z: [-0.5, 6]}
  max_tilt_deg: 35
  max_speed_m_s: 3.0
  min_altitude_m: 0.3         # enforced between the end of takeoff and the start of land
segments:
  - {kind: takeoff, altitude_m: 1.0, speed_m_s: 0.5}
  - {kind: hold, duration_s: 2.0}
  - kind: trajectory
    shape: rising_circle
    radius_m: 1.0
    omega_rad_s: 0.5
    climb_m_s: 0.1
    duration_s: 30.0
    ramp_s: 2.0
  - {kind: goto, position_enu_m: [0.0, 0.0, 2.0], speed_m_s: 0.5}
  - {kind: land, speed_m_s: 0.4}
