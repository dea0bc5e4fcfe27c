# Brisk manoeuvres for the plausibility gate (issue 23): 4 m legs at 2.5 m/s peak with the
# minimum-jerk profile's ~5 m/s² peaks, a fast figure eight and a yaw turn. Real PX4 rolled
# 52° in 120 ms in the sign(s) benchmark; no genuine sample may be rejected here. Fly with
# --controller benchmark --config configs/controller_paper.yaml as well as the default ASMC.
name: brisk
description: "4 m legs at 2.5 m/s peak, a fast figure eight, a yaw turn"
safety:
  geofence_enu_m: {x: [-4, 4], y: [-4, 4], z: [-0.5, 5]}
  max_tilt_deg: 40
  max_speed_m_s: 4.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 2.0, speed_m_s: 0.8}
  - {kind: hold, duration_s: 2.0}
  - {kind: goto, position_enu_m: [2.0, 0.0, 2.0], speed_m_s: 2.5}
  - {kind: goto, position_enu_m: [-2.0, 0.0, 2.0], speed_m_s: 2.5}
  - {kind: goto, position_enu_m: [0.0, 2.0, 2.5], speed_m_s: 2.5}
  - {kind: goto, position_enu_m: [0.0, -2.0, 1.5], speed_m_s: 2.5}
  - {kind: goto, position_enu_m: [0.0, 0.0, 2.0], speed_m_s: 2.0, yaw_deg: 90}
  - {kind: trajectory, shape: figure_eight, size_x_m: 2.0, size_y_m: 1.0, omega_rad_s: 0.9, duration_s: 16.0}
  - {kind: hold, duration_s: 2.0, yaw_deg: 0}
  - {kind: land, speed_m_s: 0.5}
