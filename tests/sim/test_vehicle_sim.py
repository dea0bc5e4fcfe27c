"""VehicleSim: the mock's physics. Ground contact, its own position loop, attitude and rate loops."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_scenario, bundled_vehicle

from asmc_offboard.sim.vehicle_sim import InnerLoopKind, VehicleSim

V, C = bundled_vehicle(), bundled_controller()


@pytest.mark.parametrize("inner", list(InnerLoopKind))
def test_that_position_mode_takes_off_and_holds(inner):
    sim = VehicleSim(V, C, inner=inner)
    sim.command_position((0.0, 0.0, 2.0))
    sim.advance(8.0)
    st = sim.state()
    np.testing.assert_allclose(st.pos_enu_m, [0, 0, 2.0], atol=0.02)
    assert not st.on_ground and st.thrust_n == pytest.approx(V.mass_kg * V.g_m_s2, rel=0.01)
    assert sim.t_s == pytest.approx(8.0)


def test_that_a_vehicle_with_motors_off_rests_on_the_ground():
    sim = VehicleSim(V, C)
    sim.command_motors_off()
    sim.advance(2.0)
    st = sim.state()
    assert st.on_ground and st.pos_enu_m[2] == 0.0 and np.all(st.vel_enu_m_s == 0.0)


def test_that_a_payload_makes_nominal_thrust_sink():
    # Scenario C's 0.83 kg plant with thrust for the nominal 0.65 kg: it cannot leave the ground.
    sim = VehicleSim(V, C, profile=bundled_scenario("C").profile)
    sim.command_attitude(0.0, 0.0, 0.0, V.mass_kg * V.g_m_s2 * 1.1)
    sim.advance(1.0)
    assert sim.state().on_ground and sim.state().mass_kg == pytest.approx(0.83)


@pytest.mark.parametrize("inner", list(InnerLoopKind))
def test_that_attitude_targets_are_tracked(inner):
    sim = VehicleSim(V, C, inner=inner)
    sim.reset(pos_enu_m=(0, 0, 20.0))
    sim.command_attitude(0.1, -0.15, 0.5, V.mass_kg * V.g_m_s2)
    sim.advance(2.0)
    np.testing.assert_allclose(sim.state().euler_rad, [0.1, -0.15, 0.5], atol=5e-3)


def test_that_body_rate_targets_are_tracked():
    sim = VehicleSim(V, C)
    sim.reset(pos_enu_m=(0, 0, 20.0))
    sim.command_body_rates((0.1, 0.0, 0.8), V.mass_kg * V.g_m_s2)
    sim.advance(0.5)
    sim.command_body_rates((0.0, 0.0, 0.8), V.mass_kg * V.g_m_s2)
    sim.advance(2.5)
    st = sim.state()
    np.testing.assert_allclose(st.body_rates_flu_rad_s, [0, 0, 0.8], atol=0.02)


def test_that_noise_is_seeded_and_bad_inputs_are_rejected():
    a = VehicleSim(V, C, seed=3, noise_std={"pos_m": 0.01}).state().pos_enu_m
    b = VehicleSim(V, C, seed=3, noise_std={"pos_m": 0.01}).state().pos_enu_m
    np.testing.assert_array_equal(a, b)
    assert np.any(a != 0.0)
    assert np.all(VehicleSim(V, C, seed=3, noise_std={"pos_m": 0.01}).state(noisy=False).pos_enu_m == 0.0)
    with pytest.raises(ValueError, match="allowed: pos_m"):
        VehicleSim(V, C, noise_std={"gps": 1.0})
    with pytest.raises(ValueError, match="non-finite"):
        VehicleSim(V, C).command_attitude(float("nan"), 0, 0, 1)
