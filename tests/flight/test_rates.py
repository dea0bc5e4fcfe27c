"""The `rates` level's torque → body-rate conversion (asmc_offboard/flight/rates.py) against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from asmc_offboard.core.kinematics import body_to_euler_rates, euler_to_body_rates
from asmc_offboard.flight import rates as R

MODEL = R.RateModel((7.5e-3, 7.5e-3, 1.3e-2), (0.03, 0.03, 0.06), (3.8, 3.8, 3.5))
RNG = np.random.default_rng(7)


def test_that_euler_and_body_rate_maps_are_inverse_and_match_the_core():
    for _ in range(200):
        eul = RNG.uniform([-0.6, -0.6, -np.pi], [0.6, 0.6, np.pi])
        w = RNG.normal(size=3)
        eta_dot = R.euler_rates_from_body(eul, w)
        assert_allclose(R.body_rates_from_euler(eul, eta_dot), w, atol=1e-12)
        assert_allclose(eta_dot, body_to_euler_rates(eul, *w), atol=1e-12)
        assert_allclose(R.body_rates_from_euler(eul, eta_dot), euler_to_body_rates(eul, *eta_dot),
                        atol=1e-12)


def test_that_a_roll_torque_at_rest_asks_tau_times_the_angular_acceleration():
    sp = R.torque_to_body_rates(MODEL, (0.003, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert_allclose(sp, [0.03 * 0.003 / 7.5e-3, 0.0, 0.0], atol=1e-15)


def test_that_a_first_order_rate_loop_delivers_the_requested_acceleration():
    # W⁻¹(ω_sp − ω)/τ must equal η̈*: a lag ω̇ = (ω_sp − ω)/τ then gives the torque's acceleration.
    checked = 0
    for _ in range(100):
        eul = RNG.uniform([-0.5, -0.5, -np.pi], [0.5, 0.5, np.pi])
        eta_dot = RNG.normal(scale=0.3, size=3)
        torque = RNG.normal(scale=1e-3, size=3)
        acc = R.euler_acceleration_from_torque(MODEL, torque, eta_dot)
        sp = R.torque_to_body_rates(MODEL, torque, eul, eta_dot)
        omega = R.body_rates_from_euler(eul, eta_dot)
        tau = np.asarray(MODEL.time_constant_s)
        if np.all(np.abs(sp) < np.asarray(MODEL.rate_max_rad_s)):
            lhs = R.euler_rates_from_body(eul, sp) - R.euler_rates_from_body(eul, omega)
            assert_allclose(lhs / tau, acc, rtol=1e-9, atol=1e-9)
            checked += 1
    assert checked >= 95


def test_that_gyroscopic_coupling_enters_the_acceleration():
    acc = R.euler_acceleration_from_torque(MODEL, (0.0, 0.0, 0.0), (0.0, 0.5, 2.0))
    ix, iy, iz = MODEL.inertia_kg_m2
    assert acc[0] == pytest.approx((iy - iz) / ix * 0.5 * 2.0)


def test_that_setpoints_are_clipped_and_bad_models_refused():
    sp = R.torque_to_body_rates(MODEL, (10.0, -10.0, 10.0), (0, 0, 0), (0, 0, 0))
    assert_allclose(sp, [3.8, -3.8, 3.5])
    with pytest.raises(ValueError, match="time_constant_s"):
        R.RateModel((1, 1, 1), (0.03, 0.0, 0.06), (1, 1, 1))


# ----------------------------------------------------------------------------- independent oracles

def _rotation(eul):
    """R = Rz(ψ) Ry(θ) Rx(φ): FLU body -> ENU world for Z-Y-X Euler angles (typed from the
    definition, not from the code)."""
    phi, theta, psi = eul
    cr, sr, cp, sp, cy, sy = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _body_rates_by_finite_difference(eul, eta_dot, h=1e-6):
    """ω from the attitude's own motion: skew(ω) = Rᵀ Ṙ with Ṙ by central differences."""
    eul, eta_dot = np.asarray(eul), np.asarray(eta_dot)
    r_dot = (_rotation(eul + h * eta_dot) - _rotation(eul - h * eta_dot)) / (2 * h)
    w = _rotation(eul).T @ r_dot
    return np.array([w[2, 1], w[0, 2], w[1, 0]])


def test_that_the_euler_rate_maps_agree_with_the_rotation_matrix_by_finite_differences():
    rng = np.random.default_rng(11)
    for _ in range(200):
        eul = rng.uniform([-1.2, -1.2, -np.pi], [1.2, 1.2, np.pi])
        eta_dot = rng.normal(size=3)
        w_fd = _body_rates_by_finite_difference(eul, eta_dot)
        assert_allclose(R.body_rates_from_euler(eul, eta_dot), w_fd, atol=1e-7)
        assert_allclose(euler_to_body_rates(eul, *eta_dot), w_fd, atol=1e-7)
        # and the inverse map takes those body rates back to the Euler rates
        assert_allclose(R.euler_rates_from_body(eul, w_fd), eta_dot, atol=1e-6)
        assert_allclose(body_to_euler_rates(eul, *w_fd), eta_dot, atol=1e-6)


def test_that_the_euler_rate_map_matches_its_closed_form_at_a_known_attitude():
    # Z-Y-X: p = φ̇ − sθ ψ̇,  q = cφ θ̇ + sφ cθ ψ̇,  r = −sφ θ̇ + cφ cθ ψ̇
    # φ = 30°, θ = 45°, ψ = 10°, η̇ = (0.1, 0.2, 0.3) rad/s:
    #   p = 0.1 − 0.70711 · 0.3 = −0.11213
    #   q = 0.86603 · 0.2 + 0.5 · 0.70711 · 0.3 = 0.17321 + 0.10607 = 0.27927
    #   r = −0.5 · 0.2 + 0.86603 · 0.70711 · 0.3 = −0.1 + 0.18371 = 0.08371
    eul = np.radians([30.0, 45.0, 10.0])
    w = R.body_rates_from_euler(eul, (0.1, 0.2, 0.3))
    assert_allclose(w, [-0.112132, 0.279271, 0.083712], atol=2e-6)


def test_that_a_pure_yaw_rate_at_a_roll_angle_shows_in_the_body_q_and_r_axes():
    # rolled 90° about x the body y axis points up (world z): ψ̇ appears as q, not r
    w = R.body_rates_from_euler((np.pi / 2, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert_allclose(w, [0.0, 1.0, 0.0], atol=1e-12)
