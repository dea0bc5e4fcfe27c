"""The sliding channel: surface dynamics on a double integrator, the adaptive laws and their bounds."""

from __future__ import annotations

import numpy as np
import pytest
from bundled_configs import bundled_controller
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from proposed_gains import proposed_xy

from asmc_offboard.config.packing import pack_channels
from asmc_offboard.core import layout as L
from asmc_offboard.core.sliding import adapt_c_hat, channel_step, init_channel

CHP = pack_channels(proposed_xy(bundled_controller()))  # the known answers assume these gains
GX = CHP[L.CH_X]          # k1 = 2, k2 = 1, C2 = 2, γ = 0.5, Γmax = 3, Ĉmax = 5


def fly_double_integrator(e0, mu, seconds, zero_surface=True, benchmark=False, dt=1e-3):
    """ẍ = u + μ with the channel's law u = −k1 ė − k2 e + U (reference at rest at 0)."""
    st_ = np.zeros(L.NCS)
    x, v = e0, 0.0
    init_channel(st_, 0, x, v, GX, zero_surface)
    out = []
    for k in range(int(seconds / dt)):
        s, sw = channel_step(st_, 0, x, v, GX, 1.0, benchmark, False, dt)
        u = -GX[L.CH_K1] * v - GX[L.CH_K2] * x + sw
        out.append((k * dt, x, v, s, sw, st_[1], st_[2]))
        v += (u + mu) * dt
        x += v * dt
    return np.array(out)


def test_that_zero_initial_surface_gives_the_nominal_error_dynamics():
    # With s(0) = 0 and no disturbance s stays ~0 and e obeys ë + 2ė + e = 0: e = (1 + t) e^-t.
    log = fly_double_integrator(1.0, 0.0, 8.0)
    t, e, s = log[:, 0], log[:, 1], log[:, 3]
    assert np.max(np.abs(s)) < 2e-3
    assert_allclose(e, (1 + t) * np.exp(-t), atol=3e-3)


def test_that_surface_obeys_sdot_equals_u_switch_plus_disturbance():
    dt = 1e-3
    log = fly_double_integrator(0.5, 0.4, 3.0, zero_surface=False, dt=dt)
    s, sw = log[:, 3], log[:, 4]
    sdot = np.diff(s) / dt
    assert_allclose(sdot[10:], (sw[:-1] + 0.4)[10:], atol=5e-3)


def test_that_disturbance_estimate_converges_to_a_constant_disturbance():
    log = fly_double_integrator(0.0, 0.8, 40.0)
    assert log[-1, 5] == pytest.approx(0.8, abs=0.02)     # Γ̂ → μ
    assert abs(log[-1, 1]) < 5e-3                          # e → 0


def test_that_benchmark_switches_with_sign_and_constant_gain():
    st_ = np.zeros(L.NCS)
    st_[1] = 0.2                       # Γ̂
    s, u = channel_step(st_, 0, 0.1, 0.3, GX, 1.0, True, False, 1e-3)
    assert s == pytest.approx(0.3 + 2 * 0.1)
    assert u == pytest.approx(-0.2 - GX[L.CH_C1] * 1.0 - GX[L.CH_C2] * s)


def test_that_gain_rises_outside_eps_and_falls_inside():
    assert adapt_c_hat(0.5, 1.0, GX, 1.0, 1e-3) > 1.0
    assert adapt_c_hat(0.01, 1.0, GX, 1.0, 1e-3) < 1.0
    assert adapt_c_hat(100.0, 1.0, GX, 1.0, 1e-3) == pytest.approx(1.0 + 50e-3)   # rate clip ±50


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1, max_size=300),
       st.sampled_from([1.0, -1.0]), st.integers(0, 5))
def test_that_adaptive_states_stay_inside_their_projections(inputs, q, channel):
    g = CHP[channel]
    st_ = np.zeros(L.NCS)
    init_channel(st_, 0, inputs[0][0], inputs[0][1], g, False)
    for e, ed in inputs:
        channel_step(st_, 0, e, ed, g, q, False, False, 0.01)
        assert 0.0 <= st_[2] <= g[L.CH_CMAX]
        assert abs(st_[1]) <= g[L.CH_GMAX]


# ----------------------------------------------------------------------------- known answers
# Each expected value below was computed by hand (a calculator on the equations of
# docs/control-law.md, "One sliding channel"), not by calling the implementation:
#   s = ė + k1 e + k2 ∫e,  U = −Γ̂ − Ĉ tanh(s/Φ) − C2 s,  Γ̂[k+1] = Γ̂ + Ts s/γ (|Γ̂| ≤ Γmax),
#   ∫e[k+1] = ∫e + Ts e;   δ = tanh(|s| − ε), ϕ = ϕup if δ > 0 else ϕdown,
#   Ĉ > 0: dĈ/dt = ϕ (σ/α)^(qδ) δ, σ = max(|s|, 1e-3);  Ĉ = 0: dĈ/dt = ϕ|s|/α;
#   Ĉ[k+1] = clip(Ĉ + Ts clip(dĈ/dt, ±50), 0, Ĉmax).

PAPER_ROLL = CHP[L.CH_ROLL]   # the paper's law: ϕup = 10, ϕdown = 5, α = 1, ε = 0.05, Ĉmax = 20


def _state(integral, gamma_hat, c_hat):
    st_ = np.zeros(L.NCS)
    st_[0], st_[1], st_[2] = integral, gamma_hat, c_hat
    return st_


def test_that_the_channel_gains_are_the_ones_the_known_answers_assume():
    assert (GX[L.CH_K1], GX[L.CH_K2], GX[L.CH_C2], GX[L.CH_GAMMA], GX[L.CH_GMAX],
            GX[L.CH_BND]) == (2.0, 1.0, 2.0, 0.5, 3.0, 1.0)
    assert (PAPER_ROLL[L.CH_PHIUP], PAPER_ROLL[L.CH_PHIDN], PAPER_ROLL[L.CH_ALPHA],
            PAPER_ROLL[L.CH_EPS], PAPER_ROLL[L.CH_CMAX]) == (10.0, 5.0, 1.0, 0.05, 20.0)
    assert PAPER_ROLL[L.CH_SFTAU] == PAPER_ROLL[L.CH_NOISEK] == PAPER_ROLL[L.CH_LEAK] == 0.0


def test_that_the_asmc_switching_term_is_c_hat_times_tanh_of_s_over_phi():
    # ∫e = 0.1, Γ̂ = 0.2, Ĉ = 1.5, e = 0.1, ė = 0.3: s = 0.3 + 2(0.1) + 1(0.1) = 0.6
    # Φ = 1:   U = −0.2 − 1.5 tanh(0.6) − 2(0.6) = −0.2 − 0.80557435 − 1.2 = −2.20557435
    st_ = _state(0.1, 0.2, 1.5)
    s, u = channel_step(st_, 0, 0.1, 0.3, GX, 1.0, False, False, 0.01)
    assert s == pytest.approx(0.6, abs=1e-15)
    assert u == pytest.approx(-2.205574350497053, abs=1e-12)
    # Φ = 0.5: U = −0.2 − 1.5 tanh(1.2) − 1.2 = −0.2 − 1.25048191 − 1.2 = −2.65048191
    g = GX.copy()
    g[L.CH_BND] = 0.5
    s, u = channel_step(_state(0.1, 0.2, 1.5), 0, 0.1, 0.3, g, 1.0, False, False, 0.01)
    assert u == pytest.approx(-2.6504819105182325, abs=1e-12)
    # and Ĉ = 0 switches nothing: U = −Γ̂ − C2 s = −1.4
    g0 = PAPER_ROLL.copy()
    g0[L.CH_K1], g0[L.CH_K2], g0[L.CH_C2] = 2.0, 1.0, 2.0
    s, u = channel_step(_state(0.1, 0.2, 0.0), 0, 0.1, 0.3, g0, 1.0, False, False, 0.01)
    assert u == pytest.approx(-1.4, abs=1e-12)


def test_that_an_unfrozen_step_integrates_the_error_and_the_disturbance_estimate():
    st_ = _state(0.1, 0.2, 1.5)
    channel_step(st_, 0, 0.1, 0.3, GX, 1.0, False, False, 0.01)
    assert st_[0] == pytest.approx(0.1 + 0.1 * 0.01, abs=1e-15)          # ∫e + Ts e = 0.101
    assert st_[1] == pytest.approx(0.2 + 0.01 * 0.6 / 0.5, abs=1e-15)    # Γ̂ + Ts s/γ = 0.212


def test_that_a_frozen_step_holds_the_integral_and_estimate_but_still_adapts_c_hat():
    free, held = _state(0.1, 0.2, 1.5), _state(0.1, 0.2, 1.5)
    s_f, u_f = channel_step(free, 0, 0.1, 0.3, GX, 1.0, False, False, 0.01)
    s_h, u_h = channel_step(held, 0, 0.1, 0.3, GX, 1.0, False, True, 0.01)
    assert (s_h, u_h) == (s_f, u_f)                 # the output of this step is unchanged
    assert held[0] == 0.1 and held[1] == 0.2         # ∫e and Γ̂ held exactly
    assert held[2] == free[2] != 1.5                 # Ĉ adapted as usual


def test_that_the_disturbance_estimate_is_projected_onto_its_bound():
    # Γ̂ = 2.999, s = 0.6: 2.999 + 0.01 (0.6 / 0.5) = 3.011 > Γmax = 3 -> 3
    st_ = _state(0.1, 2.999, 1.5)
    channel_step(st_, 0, 0.1, 0.3, GX, 1.0, False, False, 0.01)
    assert st_[1] == 3.0
    st_ = _state(0.1, -2.999, 1.5)
    channel_step(st_, 0, -0.1, -0.3, GX, 1.0, False, False, 0.01)   # s = -0.4 -> -3.007 -> -3
    assert st_[1] == -3.0


@pytest.mark.parametrize("s_val, c_hat, q, expected", [
    # s = 0.5, Ĉ = 1: δ = tanh(0.45) = 0.42189901, ϕ = 10, (0.5)^(±δ)
    (0.5, 1.0, 1.0, 1.0 + 0.01 * 3.1492290264832863),    # 10 · 0.5^0.4219 · 0.4219 = 3.14923
    (0.5, 1.0, -1.0, 1.0 + 0.01 * 5.652138003748673),    # 10 · 0.5^−0.4219 · 0.4219 = 5.65214
    # s = 0.02 (inside ε): δ = tanh(−0.03) = −0.02999100, ϕ = 5
    (0.02, 1.0, 1.0, 1.0 - 0.01 * 0.16862222397958054),  # 5 · 0.02^−0.02999 · (−0.02999)
    (0.02, 1.0, -1.0, 1.0 - 0.01 * 0.1333543488579301),  # 5 · 0.02^0.02999 · (−0.02999)
    # s = 0: σ = 1e-3, δ = tanh(−0.05) = −0.04995837: 5 · (1e-3)^−0.04996 · δ = −0.35274
    (0.0, 1.0, 1.0, 1.0 - 0.01 * 0.35273896188806797),
    # Ĉ = 0: dĈ/dt = ϕ|s|/α = 10 · 0.3 = 3
    (0.3, 0.0, 1.0, 0.03),
    # s = 100: 10 · 100^0.99999 ≈ 1000 clipped to 50 per second
    (100.0, 1.0, 1.0, 1.0 + 0.01 * 50.0),
    # at the cap: Ĉmax = 20
    (0.5, 19.99, 1.0, 20.0),
    # never negative: Ĉ = 0.001 falling at 0.3527 /s over 0.01 s -> 0
    (0.0, 0.001, 1.0, 0.0),
])
def test_that_the_switching_gain_update_matches_hand_computed_values(s_val, c_hat, q, expected):
    assert adapt_c_hat(s_val, c_hat, PAPER_ROLL, q, 0.01) == pytest.approx(expected, abs=1e-12)


def test_that_q_minus_one_raises_c_hat_faster_below_alpha_and_slower_above():
    # (σ/α)^(qδ) with δ > 0: for σ < α the q = −1 factor is > 1, for σ > α it is < 1
    # s = 0.5 (< α = 1): 5.652 /s against 3.149 /s; s = 1.5 (> α): 6.229 /s against 12.879 /s
    for s_val, faster in ((0.5, True), (1.5, False)):
        up = adapt_c_hat(s_val, 1.0, PAPER_ROLL, 1.0, 0.01) - 1.0
        down = adapt_c_hat(s_val, 1.0, PAPER_ROLL, -1.0, 0.01) - 1.0
        assert up > 0.0 and down > 0.0
        assert (down > up) is faster
    assert adapt_c_hat(1.5, 1.0, PAPER_ROLL, 1.0, 0.01) == pytest.approx(1.0 + 0.01 * 12.879019621320078)
    assert adapt_c_hat(1.5, 1.0, PAPER_ROLL, -1.0, 0.01) == pytest.approx(1.0 + 0.01 * 6.229245298495758)
