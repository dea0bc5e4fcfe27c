"""Scenario regressions (docs/model.md#scenarios; ideal actuators, proposed gains, steady state t ≥ 10 s)."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_scenario, bundled_vehicle
from proposed_gains import proposed_xy

from asmc_offboard.control import trajectories as tr
from asmc_offboard.sim.profiles import PlantProfile
from asmc_offboard.sim.report_data import flight_metrics
from asmc_offboard.sim.scenarios import Scenario
from asmc_offboard.sim.simulate import ControllerKind, run_scenario

V = bundled_vehicle()
C = bundled_controller()


@pytest.fixture(scope="module")
def flights():
    out = {}
    for name in "ABC":
        scen = bundled_scenario(name)
        for ctrl in ("asmc", "benchmark", "pid"):
            res = run_scenario(scen, ctrl, V, C)
            out[name, ctrl] = (res, flight_metrics(res, scen.steady_state_from_s,
                                                   step_response=name == "A"))
    return out


# Measured on 2026-12-15 with the default configs (deterministic: fixed step, no noise; the
# faster x/y gains of docs/control-law.md, departure 3):
# A: ss RMSE 0.000002 m, overshoot 0.0 / 0.0 / 0.0 %, 2 % settling 3.94 / 3.94 / 2.89 s;
# B: ss RMSE 0.000093 m; C: ss RMSE 0.007808 m (the proposed x/y gains gave 0.000206, 0.000603,
# 0.03802 m and settled x/y in 5.97 s). Bounds: 3x these (the acceptance bounds 10 % / 8 s / 5 cm
# are kept where they are tighter).
MEASURED_SS_RMSE_M = {"A": 0.000002, "B": 0.000093, "C": 0.007808}
MEASURED_SETTLING_S = {"x": 3.94, "y": 3.94, "z": 2.89}


def test_that_scenario_a_reaches_the_setpoint_within_bounds(flights):
    res, m = flights["A", "asmc"]
    np.testing.assert_allclose(res.state[-1, 0:3], [1.0, 1.0, 2.0], atol=1e-3)
    assert m.ss_rmse_3d_m <= 3 * MEASURED_SS_RMSE_M["A"]
    for axis in "xyz":
        assert m.axes[axis].overshoot_pct <= 0.5             # measured 0.0 %
        # settling within ±10 % of the measured time: slower and faster are both a change
        assert m.axes[axis].settling_time_s == pytest.approx(MEASURED_SETTLING_S[axis], rel=0.1)


@pytest.mark.parametrize("name", ["B", "C"])
def test_that_asmc_tracks_b_and_c_near_the_measured_rmse(flights, name):
    _, m = flights[name, "asmc"]
    assert m.ss_rmse_3d_m <= min(0.05, 3 * MEASURED_SS_RMSE_M[name])


def test_that_asmc_thrust_chatters_100x_less_than_benchmark_on_c(flights):
    _, asmc = flights["C", "asmc"]
    _, bench = flights["C", "benchmark"]
    tv_a = asmc.controls["u1_thrust_n"].tv
    tv_b = bench.controls["u1_thrust_n"].tv
    assert tv_b / tv_a >= 100.0
    assert asmc.controls["u1_thrust_n"].hf_power_fraction < bench.controls["u1_thrust_n"].hf_power_fraction


def test_that_no_controller_fails_any_scenario(flights):
    assert all(res.failed == 0 for res, _ in flights.values())


def test_that_hover_at_the_reference_stays_exactly_there():
    scen = Scenario("hover", "", 5.0, 1e-3, 1.0, tr.setpoint((0.0, 0.0, 0.0)), "setpoint",
                    PlantProfile.nominal(V.mass_kg))
    for ctrl in ControllerKind:
        res = run_scenario(scen, ctrl, V, C)
        assert np.max(np.abs(res.error)) < 1e-9, ctrl
        assert np.max(np.abs(res.state[:, 6:9])) < 1e-9, ctrl
        np.testing.assert_allclose(res.u[:, 0], V.mass_kg * V.g_m_s2, rtol=1e-12)


def test_that_q_minus_one_raises_the_switching_gain_where_the_surface_is_below_alpha():
    import dataclasses
    c_pos = proposed_xy(C)  # measured with the proposed x/y gains (the final gains below)
    c_neg = dataclasses.replace(c_pos, asmc=dataclasses.replace(c_pos.asmc, q_sign=-1))
    scen = bundled_scenario("C")
    pos = run_scenario(scen, "asmc", V, c_pos)
    neg = run_scenario(scen, "asmc", V, c_neg)
    # On C the x and y surfaces stay below α = 1, where (σ/α)^(qδ) is larger for q = −1: Ĉ rises
    # faster and decays slower, so Ĉ(q = −1) ≥ Ĉ(q = +1) at every step (measured: the final x
    # gain 1.746 against 1.413, y 0.520 against 0.342).
    for j in (0, 1):
        assert np.all(neg.c_hat[1:, j] >= pos.c_hat[1:, j] - 1e-12), j
    assert neg.c_hat[-1, 0] - pos.c_hat[-1, 0] == pytest.approx(1.7463 - 1.4132, abs=0.05)
    assert neg.c_hat[-1, 1] - pos.c_hat[-1, 1] == pytest.approx(0.5202 - 0.3421, abs=0.05)
