"""The real-time controller objects: same kernels as the simulator, explicit dt, sane outputs."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_controller, bundled_vehicle

from asmc_offboard.control.asmc import InnerAsmc, OuterAsmc
from asmc_offboard.control.trajectories import rising_circle, setpoint
from asmc_offboard.sim.vehicle_sim import InnerLoopKind, VehicleSim

V = bundled_vehicle()
C = bundled_controller()


def test_that_hover_at_reference_commands_weight_and_level():
    outer = OuterAsmc(C, V)
    cmd = outer.update((0, 0, 1), (0, 0, 0), setpoint((0, 0, 1))(0.0), 0.0, 0.01)
    assert cmd.thrust_n == pytest.approx(V.mass_kg * V.g_m_s2)
    assert (cmd.roll_rad, cmd.pitch_rad) == (0.0, 0.0)
    np.testing.assert_allclose(cmd.s, 0.0)
    assert not cmd.saturated


def test_that_a_position_error_east_tilts_towards_east():
    outer = OuterAsmc(C, V)
    cmd = outer.update((-1.0, 0, 1), (0, 0, 0), setpoint((0, 0, 1))(0.0), 0.0, 0.01)
    assert cmd.pitch_rad > 0.0 and cmd.roll_rad == pytest.approx(0.0)   # +θ accelerates +x
    assert cmd.acc_cmd_enu_m_s2[0] > 0.0


def test_that_rejecting_nonpositive_dt():
    with pytest.raises(ValueError, match="dt_s must be > 0"):
        OuterAsmc(C, V).update((0, 0, 0), (0, 0, 0), setpoint((0, 0, 0))(0.0), 0.0, 0.0)


def fly_circle(level: str, seconds: float = 20.0) -> float:
    """Outer ASMC at 100 Hz on the plant; 'attitude': the vehicle's inner ASMC tracks the angles,
    'torque': InnerAsmc at 1 kHz computes torques. Returns the steady-state RMSE (t ≥ 10 s)."""
    sim = VehicleSim(V, C, inner=InnerLoopKind.ASMC)
    outer, inner = OuterAsmc(C, V), InnerAsmc(C, V)
    ref = rising_circle()
    sq = []
    for k in range(int(seconds / 0.01)):
        t = k * 0.01
        st = sim.state()
        cmd = outer.update(st.pos_enu_m, st.vel_enu_m_s, ref(t), st.euler_rad[2], 0.01)
        if level == "attitude":
            sim.command_attitude(cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rad, cmd.thrust_n)
            sim.advance(0.01)
        else:
            for _ in range(10):
                st = sim.state()
                ic = inner.update(st.euler_rad, st.euler_rates_rad_s, cmd.roll_rad,
                                  cmd.pitch_rad, cmd.yaw_rad, cmd.thrust_n, 1e-3)
                sim.command_torques(cmd.thrust_n, ic.torque_n_m)
                sim.advance(1e-3)
        if t + 0.01 >= 10.0:
            sq.append(np.sum((sim.state().pos_enu_m - ref(t + 0.01).pos_enu_m) ** 2))
    return float(np.sqrt(np.mean(sq)))


@pytest.mark.parametrize("level", ["attitude", "torque"])
def test_that_outer_and_inner_asmc_objects_fly_the_rising_circle(level):
    # measured 2026-12-15: 0.000651 m on both levels (the vehicle's own inner loop is the same
    # InnerAsmc at 1 kHz, and the run is deterministic); bound 3x that
    assert fly_circle(level) < 3 * 0.000651


def test_that_inner_asmc_tracks_a_roll_step_through_its_filter():
    inner = InnerAsmc(C, V)
    sim = VehicleSim(V, C)
    sim.reset(pos_enu_m=(0, 0, 10.0))
    w = V.mass_kg * V.g_m_s2
    for _ in range(1000):
        st = sim.state()
        ic = inner.update(st.euler_rad, st.euler_rates_rad_s, 0.2, 0.0, 0.0, w, 1e-3)
        sim.command_torques(w, ic.torque_n_m)
        sim.advance(1e-3)
    assert sim.state().euler_rad[0] == pytest.approx(0.2, abs=2e-3)
    assert ic.att_ref_rad[0] == pytest.approx(0.2, abs=1e-3)


def test_that_a_held_inner_loop_keeps_its_integral_and_disturbance_estimate_for_one_update():
    # rates level anti-windup: a clipped rate setpoint holds ∫e and Γ̂ of the inner channels
    w = V.mass_kg * V.g_m_s2
    inner = InnerAsmc(C, V)
    for _ in range(5):   # a small roll error: Γ̂ well inside its bound of 50 rad/s²
        ic = inner.update((0.01, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, w, 0.02)
    before = ic.gamma_hat.copy()
    assert 0.0 < abs(before[0]) < 10.0
    inner.hold_integrators()
    held = inner.update((0.01, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, w, 0.02)
    np.testing.assert_array_equal(held.gamma_hat, before)
    free = inner.update((0.01, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, w, 0.02)
    assert free.gamma_hat[0] != held.gamma_hat[0]     # one update only, then it adapts again


@pytest.mark.parametrize("kind", ["asmc", "benchmark", "pid"])
def test_that_every_controller_kind_holds_a_hover(kind):
    from asmc_offboard.control.asmc import ControllerKind
    outer = OuterAsmc(C, V, ControllerKind(kind))
    cmd = outer.update((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), setpoint((0.0, 0.0, 1.0))(0.0), 0.0, 0.02)
    assert cmd.thrust_n == pytest.approx(V.mass_kg * V.g_m_s2, rel=0.05)
    assert abs(cmd.roll_rad) < 1e-6 and abs(cmd.pitch_rad) < 1e-6
