"""The sliding channel: surface dynamics on a double integrator, the adaptive laws and their bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from asmc_offboard.config import load_controller
from asmc_offboard.core import layout as L
from asmc_offboard.core.sliding import adapt_c_hat, c_hat_rate, channel_step, init_channel
from asmc_offboard.packing import pack_channels

CHP = pack_channels(load_controller())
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


@pytest.mark.parametrize("s_val, c_hat, q", [(1.0, 0.5, 1), (0.5, 0.5, 1), (0.5, 0.5, -1),
                                            (0.01, 0.5, 1), (0.3, 0.0, 1)])
def test_that_switching_gain_rate_matches_eq_26_28(s_val, c_hat, q):
    alpha, eps, up, down = 1.0, 0.05, 2.0, 1.0
    delta = math.tanh(abs(s_val) - eps)
    phi = up if delta > 0 else down
    if c_hat > 0:
        expected = phi * (max(abs(s_val), 1e-3) / alpha) ** (q * delta) * delta
    else:
        expected = phi * abs(s_val) / alpha
    assert c_hat_rate(s_val, c_hat, alpha, eps, up, down, q) == pytest.approx(expected)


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
