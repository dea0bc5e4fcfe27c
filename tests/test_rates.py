"""The `rates` level's torque → body-rate conversion (asmc_offboard/rates.py) against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from asmc_offboard import rates as R
from asmc_offboard.core.vehicle_kernel import body_to_euler_rates, euler_to_body_rates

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
