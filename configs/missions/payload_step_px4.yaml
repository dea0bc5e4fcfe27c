# A 30 % payload picked up in a hover (PX4 SIH): SIH_MASS 1.0 -> 1.3 kg at 18 s, 17.6 s to
# recover, then land. The controller's nominal mass stays: it has to estimate the extra weight
# (the ASMC's Γ̂z, flight.csv gamma_hat_z). restore_params puts SIH_MASS back after the flight.
name: payload_step_px4
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 30
  max_speed_m_s: 2.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}   # 0 - 5.6 s
  - {kind: hold, duration_s: 30.0}                     # 5.6 - 35.6 s: the step at 18 s
  - {kind: land, speed_m_s: 0.4}
actions:
  - at_s: 18
    set_param: {name: SIH_MASS, value: 1.3}
on_refused: hold
restore_params: true
