"""The mock's parameter-driven disturbances (sitl_mock/disturbances.py) against closed-form
answers: SIH's mass and thrust, SITL's wind (direction convention, height profile, slew,
turbulence), shove and engine failure, on the personalities stepped tick by tick."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest_mock import autopilot_on_sim

from sitl_mock.ardupilot import CopterAutopilot
from sitl_mock.disturbances import (
    DRAG_LIN_1_S,
    DRAG_QUAD_1_M,
    CopterSimDisturbances,
    engine_fail_input,
    wind_drag_acc_enu,
    wind_from_deg_to_enu,
)
from sitl_mock.px4 import Px4Autopilot

TICK_S = 0.002


def _hover(ap, sim, seconds: float, height_m: float = 5.0) -> None:
    """The plant held level at the nominal weight's thrust (no controller), disturbances on."""
    if sim.t_s == 0.0:
        sim.reset(pos_enu_m=(0.0, 0.0, height_m))
    for _ in range(int(round(seconds / TICK_S))):
        sim.command_attitude(0.0, 0.0, 0.0, ap.weight_nominal_n())
        ap.t_s = sim.t_s
        ap._apply_disturbances(sim.t_s, TICK_S)
        sim.advance(TICK_S)


def _vel(sim) -> np.ndarray:
    return np.array(sim.state(noisy=False).vel_enu_m_s)


def test_that_sih_mass_is_the_true_mass_relative_to_its_default_and_the_nominal_stays():
    ap, sim = autopilot_on_sim(Px4Autopilot)
    _hover(ap, sim, 0.5)
    assert _vel(sim)[2] == pytest.approx(0.0, abs=1e-9)   # the nominal weight: it hovers
    ap.params.set("SIH_MASS", 1.3)
    _hover(ap, sim, 1.0)
    # thrust m0 g on 1.3 m0: a = g (1/1.3 - 1) downwards
    assert _vel(sim)[2] == pytest.approx(9.81 * (1 / 1.3 - 1.0), rel=1e-4)
    assert sim.state(noisy=False).mass_kg == pytest.approx(1.3 * ap.vehicle.mass_kg, rel=1e-6)
    assert ap.vehicle.mass_kg == pytest.approx(0.65)       # the controller's nominal model
    assert any("true mass 1.3 x nominal" in e.text for e in ap.events)


def test_that_sih_t_max_scales_the_thrust_of_every_command():
    ap, sim = autopilot_on_sim(Px4Autopilot)
    _hover(ap, sim, 0.2)
    ap.params.set("SIH_T_MAX", 4.0)     # -20 %: the same command gives 0.8 of the thrust
    _hover(ap, sim, 1.0)
    assert _vel(sim)[2] == pytest.approx(-0.2 * 9.81, rel=2e-3)


def test_that_sitl_wind_comes_from_its_direction_and_drags_with_the_frames_coefficients():
    # SIM_WIND_DIR is where the wind comes from: 180 (south) blows north (+y ENU)
    np.testing.assert_allclose(wind_from_deg_to_enu(5.0, 180.0), [0.0, 5.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_from_deg_to_enu(5.0, 90.0), [-5.0, 0.0, 0.0], atol=1e-12)
    acc = wind_drag_acc_enu(np.array([0.0, 5.0, 0.0]), np.zeros(3), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(acc, [0.0, DRAG_LIN_1_S * 5 + DRAG_QUAD_1_M * 25, 0.0], atol=1e-9)
    # per body axis, as SITL: turned 45 deg to the wind, v|v| splits over two axes (less drag)
    turned = wind_drag_acc_enu(np.array([0.0, 5.0, 0.0]), np.zeros(3), (0.0, 0.0, math.pi / 4))
    q = DRAG_QUAD_1_M * (5 / math.sqrt(2)) ** 2 * math.sqrt(2)
    np.testing.assert_allclose(turned, [0.0, DRAG_LIN_1_S * 5 + q, 0.0], atol=1e-9)
    # SITL's default frame: 45 deg of tilt balance the drag at 15.08 m/s (SIM_Frame.cpp)
    a_ref = DRAG_LIN_1_S * 15.08 * math.cos(math.radians(45)) + DRAG_QUAD_1_M * 15.08 ** 2
    assert 0.6 * 9.80665 < a_ref < 1.2 * 9.80665
    # moving with the air: no drag
    np.testing.assert_allclose(wind_drag_acc_enu(np.array([0.0, 5.0, 0.0]),
                                                 np.array([0.0, 5.0, 0.0]), (0, 0, 0)), 0.0,
                               atol=1e-12)


def _copter_wind(params: dict[str, float], height_m: float, seconds: float, seed: int = 0):
    ap, sim = autopilot_on_sim(CopterAutopilot)
    for k, v in params.items():
        ap.params.set(k, v)
    model = CopterSimDisturbances(ap.params, ap.vehicle, seed)
    sim.reset(pos_enu_m=(0.0, 0.0, height_m))
    st = sim.state(noisy=False)
    out = []
    for i in range(int(round(seconds / TICK_S))):
        out.append(np.array(model.update(i * TICK_S, TICK_S, lambda: st).acc_enu_m_s2))
    return model, np.array(out)


def test_that_the_wind_starts_after_5_s_slews_with_wind_tc_and_follows_the_square_law():
    model, acc = _copter_wind({"SIM_WIND_SPD": 5.0, "SIM_WIND_TC": 2.0, "SIM_WIND_DIR": 0.0,
                               "SIM_WIND_T": 1}, 1.5, 9.0)
    assert np.all(acc[: int(4.99 / TICK_S)] == 0.0)           # SITL's 5 s calibration delay
    # 2 s (one time constant) after the start: 1 - 1/e of the speed
    t_tc = int(7.0 / TICK_S)
    assert model.wind_speed_active_m_s > 0.0
    _, acc_tc = _copter_wind({"SIM_WIND_SPD": 5.0, "SIM_WIND_TC": 2.0, "SIM_WIND_DIR": 0.0,
                              "SIM_WIND_T": 1}, 1.5, 7.0)
    assert acc_tc[-1][1] < 0.0                                # from the north: pushed south
    v_tc = 5.0 * (1.0 - math.exp(-1.0))
    assert -acc[t_tc][1] == pytest.approx(DRAG_LIN_1_S * v_tc + DRAG_QUAD_1_M * v_tc ** 2,
                                          rel=0.01)
    # the default profile (SIM_WIND_T 0): sqrt(15 / 60) = 0.5 of the speed at 15 m
    _, a_half = _copter_wind({"SIM_WIND_SPD": 4.0, "SIM_WIND_TC": 0.1}, 15.0, 7.0)
    assert a_half[-1][1] == pytest.approx(DRAG_LIN_1_S * 2.0 + DRAG_QUAD_1_M * 4.0,
                                          rel=1e-3)             # 4 m/s from 180 -> +y


def test_that_turbulence_has_the_configured_spread_and_repeats_with_its_seed():
    params = {"SIM_WIND_TURB": 2.0, "SIM_WIND_T": 1}
    m1, a1 = _copter_wind(params, 10.0, 8.0, seed=7)
    m2, a2 = _copter_wind(params, 10.0, 8.0, seed=7)
    _, a3 = _copter_wind(params, 10.0, 8.0, seed=8)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)
    gusts = a1[int(5.5 / TICK_S):]
    assert np.std(gusts[:, 2]) > 0.1 and np.all(np.isfinite(gusts))
    assert abs(np.mean(gusts[:, 0])) < 0.3                    # no mean wind from turbulence
    # the filtered speed's spread is SIM_WIND_TURB (stationary standard deviation)
    speeds = []
    model = CopterSimDisturbances(m1.params, m1.vehicle, 3)
    for _ in range(20000):
        model._wind_enu(10.0, TICK_S, 10.0, True)
        speeds.append(model._turb_v)
    assert np.std(speeds) == pytest.approx(2.0, rel=0.1)


def test_that_the_shove_adds_its_body_acceleration_for_its_time_and_then_clears_itself():
    ap, sim = autopilot_on_sim(CopterAutopilot)
    _hover(ap, sim, 0.1)
    v0 = _vel(sim)
    ap.params.set("SIM_SHOVE_Y", 5.0)      # FRD: to the right, yaw 0 faces east -> right is -y
    ap.params.set("SIM_SHOVE_TIME", 200)
    _hover(ap, sim, 0.5)
    dv = _vel(sim) - v0
    np.testing.assert_allclose(dv, [0.0, -1.0, 0.0], atol=0.015)   # 5 m/s^2 x 0.2 s
    assert ap.params.get("SIM_SHOVE_TIME") == 0.0                   # as SITL: shove.t.set(0)
    texts = [e.text for e in ap.events]
    assert any(t.startswith("shove: (0, 5, 0)") for t in texts) and "shove: ended" in texts[-1]


def test_that_an_engine_failure_loses_its_thrust_and_rolls_towards_the_weak_motor():
    ap, _ = autopilot_on_sim(CopterAutopilot)
    v = ap.vehicle
    per_rotor = np.full(4, v.mass_kg * v.g_m_s2 / 4.0)
    fail = engine_fail_input(per_rotor, 0b0001, 0.8, v, (0.0, 0.0, 0.0), v.mass_kg)
    # motor 1 of the + quad is the right one: 20 % of a quarter of the weight lost, upwards
    np.testing.assert_allclose(fail.acc_enu_m_s2, [0.0, 0.0, -0.2 * v.g_m_s2 / 4.0], atol=1e-12)
    roll, pitch, yaw = fail.ang_acc_rad_s2
    lost = 0.2 * per_rotor[1]
    assert roll == pytest.approx(v.arm_m * lost / v.ixx_kg_m2)   # FLU: right side down, > 0
    assert pitch == 0.0
    assert yaw == pytest.approx(-v.drag_coeff / v.thrust_coeff * lost / v.izz_kg_m2)
    # motor 3 is the front one: the nose drops (FLU pitch > 0), no roll
    front = engine_fail_input(per_rotor, 0b0100, 0.5, v, (0.0, 0.0, 0.0), v.mass_kg)
    assert front.ang_acc_rad_s2[0] == 0.0 and front.ang_acc_rad_s2[1] > 0.0
    # ENGINE_MUL's default, 0: the motor stops
    dead = engine_fail_input(per_rotor, 0b0001, 0.0, v, (0.0, 0.0, 0.0), v.mass_kg)
    assert dead.acc_enu_m_s2[2] == pytest.approx(-v.g_m_s2 / 4.0)


def test_that_engine_fail_is_a_bitmask_on_the_wire_and_rolls_the_plant():
    ap, sim = autopilot_on_sim(CopterAutopilot)
    spec = ap.params.spec("SIM_ENGINE_FAIL")
    assert spec.is_integer and spec.default == 0 and ap.params.get("SIM_ENGINE_MUL") == 0.0
    _hover(ap, sim, 0.1)
    ap.params.set("SIM_ENGINE_MUL", 0.8)
    ap.params.set("SIM_ENGINE_FAIL", 1)
    _hover(ap, sim, 0.05)
    st = sim.state(noisy=False)
    assert st.euler_rates_rad_s[0] > 0.0 and st.vel_enu_m_s[2] < 0.0
    assert any("SIM_ENGINE_FAIL mask 1 at SIM_ENGINE_MUL 0.8" in e.text for e in ap.events)


@pytest.mark.parametrize("cls, names", [
    (Px4Autopilot, {"SIH_MASS": 1.0, "SIH_T_MAX": 5.0}),
    (CopterAutopilot, {"SIM_WIND_SPD": 0.0, "SIM_WIND_DIR": 180.0, "SIM_WIND_TURB": 0.0,
                       "SIM_WIND_TC": 5.0, "SIM_WIND_T": 0, "SIM_WIND_T_ALT": 60.0,
                       "SIM_SHOVE_X": 0.0, "SIM_SHOVE_Y": 0.0, "SIM_SHOVE_Z": 0.0,
                       "SIM_SHOVE_TIME": 0, "SIM_ENGINE_MUL": 0.0, "SIM_ENGINE_FAIL": 0}),
])
def test_that_the_disturbance_parameters_default_as_the_real_simulators(cls, names):
    ap, _ = autopilot_on_sim(cls)
    assert {k: ap.params.get(k) for k in names} == names
