# Weaker propulsion in a hover (PX4 SIH): SIH_T_MAX 5.0 -> 4.0 N per propeller (-20 %) at 18 s,
# so every thrust command gives 80 % of the force it gave; restored after the flight.
name: thrust_loss_px4
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 30
  max_speed_m_s: 2.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}   # 0 - 5.6 s
  - {kind: hold, duration_s: 30.0}                     # 5.6 - 35.6 s: the loss at 18 s
  - {kind: land, speed_m_s: 0.4}
actions:
  - at_s: 18
    set_param: {name: SIH_T_MAX, value: 4.0}
on_refused: hold
restore_params: true
