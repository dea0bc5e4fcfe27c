# A payload dropped in a hover (PX4 SIH): the vehicle leaves 30 % heavy (SIH_MASS 1.3 kg from
# arming, absorbed during the climb and 12 s of hover) and drops it at 18 s (SIH_MASS back to
# 1.0): the drop is measured against a settled heavy hover. restore_params sets the value read
# before the flight (1.0) again on every exit.
name: payload_drop_px4
safety:
  geofence_enu_m: {x: [-2, 2], y: [-2, 2], z: [-0.5, 3]}
  max_tilt_deg: 30
  max_speed_m_s: 2.0
  min_altitude_m: 0.3
segments:
  - {kind: takeoff, altitude_m: 1.5, speed_m_s: 0.5}   # 0 - 5.6 s, heavy from 0 s
  - {kind: hold, duration_s: 30.0}                     # 5.6 - 35.6 s: the drop at 18 s
  - {kind: land, speed_m_s: 0.4}
actions:
  - at_s: 0
    set_param: {name: SIH_MASS, value: 1.3}
  - at_s: 18
    set_param: {name: SIH_MASS, value: 1.0}
on_refused: hold
restore_params: true
