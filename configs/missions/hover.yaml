# Take off to 1 m, hover for 10 s and land: the shortest sensible flight.
name: hover
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 30
  max_speed_m_s: 2.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.0, speed_m_s: 0.5}
  - {kind: hold, duration_s: 10.0}
  - {kind: land, speed_m_s: 0.4}
