# Every segment kind and trajectory shape once: a demonstration / preview mission.
name: tour
safety:
  geofence_enu_m: {x: [-6, 6], y: [-6, 6], z: [-0.5, 8]}
  max_tilt_deg: 35
  max_speed_m_s: 3.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}
  - {kind: hold, duration_s: 2.0, yaw_deg: 0}
  - {kind: goto, position_enu_m: [1.0, 0.0, 1.5], speed_m_s: 0.6}
  - {kind: trajectory, shape: circle, radius_m: 1.0, omega_rad_s: 0.6, duration_s: 14.0}
  - {kind: trajectory, shape: figure_eight, size_x_m: 1.5, size_y_m: 0.8, omega_rad_s: 0.4, duration_s: 18.0}
  - {kind: trajectory, shape: line, direction_enu: [-1, 1, 0], speed_m_s: 0.5, duration_s: 6.0}
  - {kind: trajectory, shape: helix, radius_m: 0.8, omega_rad_s: 0.6, climb_m_s: 0.15, duration_s: 12.0}
  - {kind: hold, duration_s: 2.0, yaw_deg: 45}
  - {kind: goto, position_enu_m: [0.0, 0.0, 1.5], duration_s: 8.0}
  - {kind: land, speed_m_s: 0.4}
