"""Eq. 8-10 model: mixer inverse, rotor limits with yaw priority, hover equilibrium, known terms."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_scenario, bundled_vehicle
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from asmc_offboard.config.packing import pack_vehicle
from asmc_offboard.core import dynamics as D
from asmc_offboard.sim.profiles import PlantProfile

V = bundled_vehicle()
L_, B, DR = V.arm_m, V.thrust_coeff, V.drag_coeff
WMAX = V.omega_max_rad_s**2


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 2e5), min_size=4, max_size=4))
def test_that_mixer_inverse_recovers_rotor_speeds(w):
    u = np.zeros(4)
    D.rotor_sq_to_inputs(np.array(w), L_, B, DR, u)
    back = np.zeros(4)
    D.mix_to_rotor_sq(u[0], u[1], u[2], u[3], L_, B, DR, back)
    assert_allclose(back, w, rtol=1e-9, atol=1e-6)


def test_that_hover_rotor_speed_matches_spec():
    assert V.hover_omega_rad_s == pytest.approx(226.0, abs=1.5)   # docs/model.md: ≈ 226 rad/s


@settings(max_examples=200, deadline=None)
@given(st.floats(0.0, 14.0), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.2, 0.2))
def test_that_limited_mixer_stays_in_bounds(u1, u2, u3, u4):
    w = np.zeros(4)
    D.limited_rotor_sq(u1, u2, u3, u4, L_, B, DR, WMAX, w)
    assert np.all(w >= -1e-9) and np.all(w <= WMAX + 1e-6)


def test_that_yaw_has_lowest_priority_when_rotors_saturate():
    # Thrust near the limit with a roll torque: the yaw demand must give way, roll must not.
    u1, u2, u3, u4 = 0.8 * 4 * B * WMAX, 0.3, 0.0, 0.2
    w = np.zeros(4)
    D.limited_rotor_sq(u1, u2, u3, u4, L_, B, DR, WMAX, w)
    out = np.zeros(4)
    D.rotor_sq_to_inputs(w, L_, B, DR, out)
    assert out[0] == pytest.approx(u1, rel=1e-9)
    assert out[1] == pytest.approx(u2, rel=1e-9)
    assert 0.0 <= out[3] < u4            # yaw reduced, same sign
    assert np.max(w) == pytest.approx(WMAX, rel=1e-9)


def test_that_hover_is_an_equilibrium():
    vp = pack_vehicle(V)
    pr = PlantProfile.nominal(V.mass_kg).pack()
    x = np.zeros(12)
    x[2] = 1.0
    u = np.array([V.mass_kg * V.g_m_s2, 0.0, 0.0, 0.0])
    w, ua = np.zeros(4), np.zeros(4)
    work = D.new_work()
    for k in range(1000):
        om = D.actuate(u, vp, w, ua)
        D.rk4_step(x, ua, om, vp, pr, k * 1e-3, 1e-3, work)
    assert_allclose(x, [0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0], atol=1e-12)
    assert np.sqrt(w) == pytest.approx(np.full(4, V.hover_omega_rad_s))


def test_that_derivative_has_the_gyroscopic_and_coupling_terms():
    vp = pack_vehicle(V)
    x = np.zeros(12)
    x[9:12] = (0.3, -0.2, 0.5)          # φ̇, θ̇, ψ̇
    dx = np.zeros(12)
    om_d = 40.0
    D.derivative(x, np.array([0.0, 0.01, -0.02, 0.003]), om_d, V.mass_kg, np.zeros(6), vp, dx)
    ix, iy, iz, jr = V.ixx_kg_m2, V.iyy_kg_m2, V.izz_kg_m2, V.jr_kg_m2
    assert dx[9] == pytest.approx((iy - iz) / ix * -0.2 * 0.5 + jr / ix * -0.2 * om_d + 0.01 / ix)
    assert dx[10] == pytest.approx((iz - ix) / iy * 0.3 * 0.5 + jr / iy * 0.3 * om_d - 0.02 / iy)
    assert dx[11] == pytest.approx((ix - iy) / iz * 0.3 * -0.2 + 0.003 / iz)
    assert dx[5] == pytest.approx(-V.g_m_s2)


def test_that_mass_and_disturbance_profiles_follow_scenario_c():
    prof = bundled_scenario("C").profile
    pr = prof.pack()
    assert D.plant_mass(pr, 0.0) == pytest.approx(0.83)
    assert D.plant_mass(pr, 15.0) == pytest.approx(0.74)
    assert D.plant_mass(pr, 30.0) == pytest.approx(0.65)
    mu = np.zeros(6)
    D.disturbance(pr, 21.0, mu)
    assert_allclose(mu[:3], [0.5 * np.sin(10.5), 0.5 * np.sin(6.3 + 0.5), 0.5 * np.sin(8.4) + 0.5])
    assert_allclose(prof.disturbance_at(21.0), mu)
