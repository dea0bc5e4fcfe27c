# The 300 s hover of the real-autopilot acceptance (docs/results/real-autopilots.md): the adaptive switching
# gain under estimate noise and loop lag alone. Fly it with benchmarks/sitl_campaign.py --mission
# benchmarks/missions/hover_300s.yaml; scripts/hover_report.py reads the logs.
name: hover-300
description: "300 s hover at 2 m (issue 11: the switching gain under estimate noise alone)"
safety:
  geofence_enu_m: {x: [-3, 3], y: [-3, 3], z: [-0.5, 4]}
  max_tilt_deg: 35
  max_speed_m_s: 3.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 2.0, speed_m_s: 0.5}
  - {kind: hold, duration_s: 300.0}
  - {kind: land, speed_m_s: 0.4}
