# Bouabdallah's OS4 quadrotor (docs/model.md; the same authors' IJSSIS 13(1), 2020).
# Every value carries its unit in the key name or the comment.
vehicle:
  name: OS4
  mass_kg: 0.65            # nominal take-off mass
  g_m_s2: 9.81
  arm_m: 0.23              # rotor arm length l (dropped in the seed's Eq. 9)
  ixx_kg_m2: 7.5e-3
  iyy_kg_m2: 7.5e-3
  izz_kg_m2: 1.3e-2
  jr_kg_m2: 6.0e-5         # rotor inertia (gyroscopic term)
  thrust_coeff: 3.13e-5    # b, N s^2
  drag_coeff: 7.5e-7       # d, N m s^2
  omega_max_rad_s: 335.0   # PROPOSED (not recoverable from the paper): rotor speed limit
  rotor_limits: false      # the paper's scenarios use ideal actuators; true for stress tests
